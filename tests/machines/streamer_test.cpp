// The streamer's behaviours against the simulated controller: check mode, a controller in alarm,
// a cancel, send-response, a line lost whole on the wire.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <thread>

#include "sim_fixture.h"

using namespace machines;
using namespace machines::sim;

namespace {

class StreamerTest : public ::testing::Test {
 protected:
  void StartSim(GrblSimConfig cfg = Config(), std::vector<Fault> faults = {}) {
    server_ = std::make_unique<GrblServer>(cfg, std::move(faults));
    ASSERT_TRUE(server_->ListenTcp("127.0.0.1", 0).ok());
    server_->Start();
  }
  static GrblSimConfig Config() {
    GrblSimConfig c;
    c.timeScale = 40;
    c.accelMmPerS2 = 2000;
    c.maxRateMmPerMin = 12000;
    c.statusMask = 3;
    return c;
  }
  void TearDown() override {
    if (server_) server_->Stop();
  }
  StreamResult Send(const toolpath::Program& p, const StreamOptions& o, Streamer* s = nullptr,
                    const ProgressFn& progress = {}) {
    auto l = OpenTcp("127.0.0.1", server_->port(), 2.0);
    EXPECT_TRUE(l.ok()) << l.status().ToString();
    if (!l.ok()) return {};
    Streamer local;
    StreamResult r = (s ? *s : local).Stream(**l, p, "t.ngc", o, progress);
    (*l)->Close();
    return r;
  }
  std::unique_ptr<GrblServer> server_;
};

}  // namespace

TEST_F(StreamerTest, CheckModeReportsEveryErrorAndMovesNothing) {
  StartSim();
  toolpath::Program p = machines_test::WaveProgram(200);
  p.lines[50] = "G1 X1 Y2 X3";  // repeated word: error:25
  p.lines[120] = "G1 X5 M6";    // grbl has no M6: error:20
  StreamOptions o;
  o.checkMode = true;
  o.stopOnError = false;
  const StreamResult r = Send(p, o);
  EXPECT_FALSE(r.status.ok());
  EXPECT_EQ(r.reason, StopReason::kError);
  ASSERT_EQ(r.errors.size(), 2u);
  EXPECT_EQ(r.errors[0].line, 51);
  EXPECT_EQ(r.errors[0].code, 25);
  EXPECT_EQ(r.errors[1].line, 121);
  EXPECT_EQ(r.errors[1].code, 20);
  EXPECT_EQ(r.linesAcked, static_cast<int64_t>(p.lines.size()));  // every line answered
  EXPECT_EQ(r.status.loc().line, 51);
  EXPECT_TRUE(server_->ExecutedLines().empty());
  EXPECT_EQ(server_->Stats().blocksExecuted, 0);
  // Check mode is off again: the same program, fixed, runs.
  p.lines[50] = "G1 X1 Y2";
  p.lines[120] = "G1 X5";
  const StreamResult run = Send(p, StreamOptions{});
  ASSERT_TRUE(run.status.ok()) << run.status.ToString();
  EXPECT_EQ(server_->ExecutedLines(), p.lines);
}

TEST_F(StreamerTest, ControllerInAlarmIsRefusedUnlessUnlockedOrHomed) {
  GrblSimConfig c = Config();
  c.homingEnabled = true;  // grbl with homing starts in alarm
  StartSim(c);
  const toolpath::Program p = machines_test::WaveProgram(50);
  const StreamResult refused = Send(p, StreamOptions{});
  EXPECT_EQ(refused.reason, StopReason::kRefused);
  EXPECT_EQ(refused.status.code(), gbuf::ErrorCode::kControllerAlarm);
  EXPECT_NE(refused.status.message().find("--home"), std::string::npos) << refused.status.message();
  EXPECT_NE(refused.status.message().find("--unlock"), std::string::npos);
  EXPECT_TRUE(server_->ExecutedLines().empty());
  StreamOptions home;
  home.home = true;
  const StreamResult homed = Send(p, home);
  ASSERT_TRUE(homed.status.ok()) << homed.status.ToString();
  EXPECT_EQ(server_->ExecutedLines(), p.lines);
}

// Ctrl-C: hold, wait until the machine stands, reset — no alarm (a reset in Hold:0 keeps the
// position), and the exact line to resume at.
TEST_F(StreamerTest, CancelHoldsResetsAndNamesTheResumeLine) {
  StartSim();
  const toolpath::Program p = machines_test::WaveProgram(4000);
  Streamer s;
  StreamOptions o;
  o.lineBlocks.assign(p.lines.size(), 1);
  o.lineBlocks[0] = o.lineBlocks[1] = 0;  // the comment and the modal line
  o.lineBlocks.back() = 0;                // M2
  o.progressIntervalS = 0.01;
  const StreamResult r = Send(p, o, &s, [&](const StreamProgress& pr) {
    if (pr.linesAcked > 1000) s.Cancel();
  });
  EXPECT_EQ(r.reason, StopReason::kCancelled);
  EXPECT_EQ(r.status.code(), gbuf::ErrorCode::kCancelled);
  EXPECT_TRUE(r.resumeExact);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const auto ran = server_->ExecutedLines();
  EXPECT_EQ(static_cast<size_t>(r.resumeLine), ran.size() + 1);
  EXPECT_EQ(server_->Stats().alarm, 0);
  for (size_t i = 0; i < ran.size(); ++i) ASSERT_EQ(ran[i], p.lines[i]);
}

TEST_F(StreamerTest, SendResponseKeepsOneLineInFlight) {
  StartSim();
  const toolpath::Program p = machines_test::WaveProgram(300);
  StreamOptions o;
  o.flow = FlowControl::kSendResponse;
  const StreamResult r = Send(p, o);
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  size_t longest = 0;
  for (const auto& l : p.lines) longest = std::max(longest, l.size() + 1);
  EXPECT_LE(static_cast<size_t>(r.maxBytesInFlight), longest);
  EXPECT_EQ(server_->ExecutedLines(), p.lines);
}

// A whole line lost on the wire: the controller never saw it and goes idle; the sender, still
// waiting for one reply, says so within its limit instead of hanging.
TEST_F(StreamerTest, ALineLostWholeIsReportedNotWaitedForever) {
  auto f = ParseFault("drop-bytes:100:200");
  ASSERT_TRUE(f.ok());
  StartSim(Config(), {*f});
  const toolpath::Program p = machines_test::WaveProgram(300);
  StreamOptions o;
  o.idleReplyTimeoutS = 1.0;
  const auto t0 = std::chrono::steady_clock::now();
  const StreamResult r = Send(p, o);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.reason, StopReason::kLostLine) << r.status.ToString();
  EXPECT_EQ(r.status.code(), gbuf::ErrorCode::kTimeout);
  EXPECT_NE(r.status.message().find("lost on the wire"), std::string::npos) << r.status.message();
  EXPECT_LT(took, 15.0);
  EXPECT_EQ(server_->ExecutedLines().size(), p.lines.size() - 1);
}

TEST_F(StreamerTest, NothingAnswersOnAPortThatIsNotGrbl) {
  // A TCP peer that accepts and says nothing: the connect phase gives up within its limits.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::listen(fd, 1);
  auto l = OpenTcp("127.0.0.1", ntohs(a.sin_port), 2.0);
  ASSERT_TRUE(l.ok());
  StreamOptions o;
  o.connectWaitS = 0.3;
  o.resetTimeoutS = 0.3;
  Streamer s;
  const StreamResult r = s.Stream(**l, machines_test::WaveProgram(5), "t.ngc", o);
  EXPECT_EQ(r.status.code(), gbuf::ErrorCode::kTimeout);
  EXPECT_NE(r.status.message().find("no grbl answered"), std::string::npos) << r.status.message();
  ::close(fd);
}
