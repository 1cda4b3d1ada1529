// Each injected fault ends in a clear state — the sender stops and names the line and why — and a
// second send from the line it gives, with the modal state rebuilt (postproc::PlanResume),
// completes the job: the simulator's executed-line log is the program's lines up to the stop,
// then the resume preamble, then the program from the resume line, each line run in the same
// program state (position, feed, spindle, coolant, units, distance mode, plane) as in an
// uninterrupted run.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"
#include "postproc/resume.h"
#include "sim_fixture.h"

using namespace machines;
using namespace machines::sim;

namespace {

// Planner blocks per line, as grbl makes them: one per straight move that goes somewhere, arcs
// cut into floor(½·|θ|·r / √(tol·(2r − tol))) segments (grbl's mc_arc).
std::vector<int32_t> BlocksPerLine(const toolpath::Program& prog, double arcTolMm) {
  postproc::ReaderOptions ro;
  ro.dialect = postproc::FindDialect("grbl");
  ro.start = toolpath::Point3{0, 0, 0};
  auto r = postproc::ReadGcode(prog.Text(), "t.ngc", ro);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  std::vector<int32_t> blocks(prog.lines.size(), 0);
  if (!r.ok()) return blocks;
  toolpath::Point3 cur = r->toolpath.start();
  for (size_t k = 0; k < r->toolpath.size(); ++k) {
    const toolpath::Move& m = r->toolpath.moves()[k];
    const int line = r->toolpath.line(k);
    int n = 0;
    if (auto* a = std::get_if<toolpath::Arc>(&m)) {
      const auto ps = toolpath::ToPlane(cur, a->plane), pc = toolpath::ToPlane(a->center, a->plane);
      const double rad = std::hypot(ps.u - pc.u, ps.v - pc.v);
      n = static_cast<int>(std::max(1.0, std::floor(0.5 * toolpath::ArcSweep(cur, *a) * rad /
                                                     std::sqrt(arcTolMm * (2 * rad - arcTolMm)))));
    } else if (toolpath::IsMotion(m)) {
      n = toolpath::Distance(cur, toolpath::EndOf(m, cur)) > 1e-9 ? 1 : 0;
    }
    if (line >= 1) blocks[static_cast<size_t>(line) - 1] += n;
    cur = toolpath::EndOf(m, cur);
  }
  return blocks;
}

// The program state after each line of an uninterrupted run: the reference a resumed run must
// match line for line.
std::vector<postproc::ModalState> ReferenceStates(const toolpath::Program& prog) {
  postproc::ReaderOptions ro;
  ro.dialect = postproc::FindDialect("grbl");
  ro.start = toolpath::Point3{0, 0, 0};
  ro.workOffsetsGiven = true;
  postproc::LineReader r("ref", ro);
  std::vector<postproc::ModalState> out;
  std::vector<toolpath::Move> moves;
  for (size_t i = 0; i < prog.lines.size(); ++i) {
    EXPECT_TRUE(r.Read(prog.lines[i], static_cast<int>(i + 1), moves).ok());
    out.push_back(r.State());
  }
  return out;
}

GrblSimConfig Machine() {
  GrblSimConfig c;
  c.timeScale = 100;  // a 3000-line job of ~60 s machine time in ~0.6 s
  c.accelMmPerS2 = 1000;
  c.maxRateMmPerMin = 8000;
  c.statusMask = 3;
  return c;
}

class FaultTest : public ::testing::Test {
 protected:
  void StartSim(std::vector<Fault> faults, bool pty = false, GrblSimConfig cfg = Machine()) {
    server_ = std::make_unique<GrblServer>(cfg, std::move(faults));
    pty_ = pty;
    if (pty) {
      path_ = machines_test::TempPath("grbl");
      ASSERT_TRUE(server_->OpenPty(path_).ok());
    } else {
      ASSERT_TRUE(server_->ListenTcp("127.0.0.1", 0).ok());
    }
    server_->Start();
  }
  void TearDown() override {
    if (server_) server_->Stop();
  }

  StreamResult Send(const StreamOptions& o) {
    std::unique_ptr<Link> link;
    if (pty_) {
      auto l = OpenSerial(path_, SerialOptions{});
      EXPECT_TRUE(l.ok()) << l.status().ToString();
      if (!l.ok()) return {};
      link = std::move(*l);
    } else {
      auto l = OpenTcp("127.0.0.1", server_->port(), 2.0);
      EXPECT_TRUE(l.ok()) << l.status().ToString();
      if (!l.ok()) return {};
      link = std::move(*l);
    }
    Streamer s;
    StreamResult r = s.Stream(*link, prog_, "rich.ngc", o);
    link->Close();
    return r;
  }

  StreamOptions BaseOptions() const {
    StreamOptions o;
    o.lineBlocks = BlocksPerLine(prog_, Machine().arcToleranceMm);
    o.programVerified = true;
    return o;
  }

  // Lines the simulator has executed once it has settled (a dropped link leaves it running).
  std::vector<std::string> Settled() {
    std::vector<std::string> last = server_->ExecutedLines();
    for (int i = 0; i < 100; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      std::vector<std::string> now = server_->ExecutedLines();
      if (now.size() == last.size()) return now;
      last = std::move(now);
    }
    return last;
  }

  // Runs the first send (expected to stop), resumes from the line it names, and checks both logs
  // and the program state of every resumed line.
  void StopAndResume(StopReason want, gbuf::ErrorCode code, const std::string& say, int faultLine,
                     bool exactResume, StreamOptions first) {
    const StreamResult r1 = Send(first);
    ASSERT_FALSE(r1.status.ok());
    EXPECT_EQ(r1.reason, want) << r1.status.ToString();
    EXPECT_EQ(r1.status.code(), code) << r1.status.ToString();
    const std::string msg = r1.status.ToString();
    std::printf("stop: %s\n", msg.c_str());
    EXPECT_NE(msg.find(say), std::string::npos) << msg;
    // The message names the line (file:line) and its move and operation.
    EXPECT_NE(msg.find("rich.ngc:"), std::string::npos) << msg;
    EXPECT_NE(msg.find(", move "), std::string::npos) << msg;
    EXPECT_NE(msg.find("--from-line " + std::to_string(r1.resumeLine)), std::string::npos) << msg;
    const std::vector<std::string> log1 = Settled();
    const size_t k = log1.size();
    // What ran is a prefix of the program, and nothing after the resume line ran unless it was
    // already in the controller when the link dropped.
    ASSERT_LE(k, prog_.lines.size());
    for (size_t i = 0; i < k; ++i) ASSERT_EQ(log1[i], prog_.lines[i]) << "line " << i + 1;
    EXPECT_GE(r1.resumeLine, 1);
    EXPECT_LE(static_cast<size_t>(r1.resumeLine), k + 1) << "the resume line would skip lines that never ran";
    if (exactResume) {
      EXPECT_EQ(static_cast<size_t>(r1.resumeLine), k + 1);
      EXPECT_TRUE(r1.resumeExact);
    }
    if (faultLine > 0) {
      EXPECT_LE(r1.resumeLine, faultLine);
    }
    // Resume.
    postproc::ResumeOptions ro;
    ro.reader.dialect = postproc::FindDialect("grbl");
    ro.dialect = ro.reader.dialect;
    auto plan = postproc::PlanResume(prog_.Text(), "rich.ngc", r1.resumeLine, ro);
    ASSERT_TRUE(plan.ok()) << plan.status().ToString();
    StreamOptions second = BaseOptions();
    second.preamble = plan->preamble;
    second.firstLine = plan->line;
    second.unlock = true;
    const StreamResult r2 = Send(second);
    ASSERT_TRUE(r2.status.ok()) << r2.status.ToString();
    const std::vector<std::string> log = Settled();
    const std::vector<ExecutedLine> trace = server_->ExecutedTrace();
    ASSERT_EQ(log.size(), k + plan->preamble.size() + (prog_.lines.size() - static_cast<size_t>(plan->line) + 1));
    for (size_t i = 0; i < plan->preamble.size(); ++i) EXPECT_EQ(log[k + i], plan->preamble[i]);
    const std::vector<postproc::ModalState> ref = ReferenceStates(prog_);
    for (size_t j = static_cast<size_t>(plan->line); j <= prog_.lines.size(); ++j) {
      const size_t at = k + plan->preamble.size() + (j - static_cast<size_t>(plan->line));
      ASSERT_EQ(log[at], prog_.lines[j - 1]) << "line " << j;
      const ExecutedLine& t = trace[at];
      const postproc::ModalState& s = ref[j - 1];
      // Same text read in the same state gives the same numbers, bit for bit.
      ASSERT_EQ(t.end.x, s.pos.x) << "line " << j;
      ASSERT_EQ(t.end.y, s.pos.y) << "line " << j;
      ASSERT_EQ(t.end.z, s.pos.z) << "line " << j;
      ASSERT_EQ(t.feedMmPerMin, s.feedMmPerMin) << "line " << j;
      ASSERT_EQ(t.rpm, s.rpm) << "line " << j;
      ASSERT_EQ(t.spindle, s.spindle) << "line " << j;
      ASSERT_EQ(t.flood, s.flood) << "line " << j;
      ASSERT_EQ(t.absolute, s.absolute) << "line " << j;
      ASSERT_EQ(t.inch, s.inch) << "line " << j;
      ASSERT_EQ(t.plane, s.plane) << "line " << j;
    }
  }

  toolpath::Program prog_ = machines_test::RichProgram(3000);
  std::unique_ptr<GrblServer> server_;
  bool pty_ = false;
  std::string path_;
};

Fault F(const std::string& spec) {
  auto f = ParseFault(spec);
  EXPECT_TRUE(f.ok()) << f.status().ToString();
  return f.ok() ? *f : Fault{};
}

}  // namespace

TEST_F(FaultTest, ErrorOnALine) {
  StartSim({F("error:1200:22")});
  StopAndResume(StopReason::kError, gbuf::ErrorCode::kControllerError, "error:22", 1200, true, BaseOptions());
}

TEST_F(FaultTest, AlarmMidJob) {
  StartSim({F("alarm:1700")});
  StopAndResume(StopReason::kAlarm, gbuf::ErrorCode::kControllerAlarm, "ALARM:1", 1700, false, BaseOptions());
}

TEST_F(FaultTest, DroppedLineEnd) {
  // The line end of line 900 is lost: it runs into line 901, the controller refuses the
  // merged block, and the sender says the program's line was valid.
  StartSim({F("drop-bytes:900")});
  StopAndResume(StopReason::kError, gbuf::ErrorCode::kControllerError, "garbled on the wire", 900, false, BaseOptions());
}

TEST_F(FaultTest, LinkDropsOverTcp) {
  StartSim({F("disconnect:1500")});
  StopAndResume(StopReason::kLinkLost, gbuf::ErrorCode::kLinkLost, "closed", 0, false, BaseOptions());
}

TEST_F(FaultTest, LinkDropsOverPty) {
  StartSim({F("disconnect:800")}, true);
  StopAndResume(StopReason::kLinkLost, gbuf::ErrorCode::kLinkLost, "unanswered", 0, false, BaseOptions());
}

TEST_F(FaultTest, ControllerStalls) {
  StartSim({F("stall:1000:2")});
  StreamOptions o = BaseOptions();
  o.silenceTimeoutS = 1.0;
  StopAndResume(StopReason::kStall, gbuf::ErrorCode::kTimeout, "stopped answering", 1000, false, o);
}
