// Nothing lost on a kill: `gbcam mill` interrupted mid-run by SIGTERM or SIGINT leaves no
// partial and no temporary file in its output folder, every file there is whole (each program
// reads back to its M30; the report is absent since the run did not finish), and stderr says
// which outputs finished — exactly the files that are there.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "postproc/gcode_reader.h"

extern char** environ;

namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A three-operation job on the chamfer sample at a coarse pitch: about 3 s, its first program
// written a fraction of a second in, the rest over the following seconds.
fs::path WriteJob(const fs::path& dir) {
  fs::create_directories(dir);
  fs::copy_file(PROJECT_SOURCE "/samples/chamfer/chamfer.toml", dir / "chamfer.toml",
                fs::copy_options::overwrite_existing);
  std::ofstream(dir / "job.toml") << "[job]\npart = \"chamfer.toml\"\npitch = 0.25\nverify_pitch = 0.1\n"
                                     "[stock]\nmargin = 0\nabove = 0.5\n"
                                     "[[operation]]\nname = \"a\"\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = 2.0\n"
                                     "[[operation]]\nname = \"b\"\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = 1.0\nscallop = 0.01\n"
                                     "[[operation]]\nname = \"c\"\nstrategy = \"raster\"\ntool = \"ball:4\"\nstepover = 1.0\n";
  return dir / "job.toml";
}

struct Outcome {
  bool signalled = false;
  int signal = 0;
  int exitCode = -1;
  std::string stderrText;
};

// Runs gbcam mill JOB --out OUT, sends `sig` once `trigger` exists in OUT (or, when `trigger`
// is empty, once OUT exists: gbcam is past start-up, its handler installed), and waits for the
// end (at most 90 s, then SIGKILL).
Outcome RunAndInterrupt(const fs::path& job, const fs::path& out, int sig, const std::string& trigger) {
  const fs::path errFile = out.parent_path() / (out.filename().string() + ".stderr");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 2, errFile.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  const std::string bin = GBCAM_BIN, jobS = job.string(), outS = out.string();
  char* argv[] = {const_cast<char*>(bin.c_str()), const_cast<char*>("mill"), const_cast<char*>(jobS.c_str()),
                  const_cast<char*>("--out"), const_cast<char*>(outS.c_str()), nullptr};
  pid_t pid = -1;
  EXPECT_EQ(posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv, environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  Outcome o;
  if (pid <= 0) return o;
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::steady_clock::now() - t0; };
  int status = 0;
  bool done = false;
  {
    const fs::path wait = trigger.empty() ? out : out / trigger;
    while (!fs::exists(wait) && elapsed() < std::chrono::seconds(60)) {
      if (waitpid(pid, &status, WNOHANG) == pid) {
        done = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  if (!done) {
    kill(pid, sig);
    while (waitpid(pid, &status, WNOHANG) != pid) {
      if (elapsed() > std::chrono::seconds(90)) {
        kill(pid, SIGKILL);
        waitpid(pid, &status, 0);
        ADD_FAILURE() << "gbcam did not end after the signal";
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  o.signalled = WIFSIGNALED(status);
  o.signal = o.signalled ? WTERMSIG(status) : 0;
  o.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  o.stderrText = Slurp(errFile);
  return o;
}

void CheckNothingLost(int sig, const std::string& trigger) {
  const fs::path dir = fs::temp_directory_path() / ("gbcam-interrupt-" + std::to_string(::getpid()) + "-" +
                                                    std::to_string(sig) + (trigger.empty() ? "-now" : ""));
  fs::remove_all(dir);
  const fs::path job = WriteJob(dir);
  const fs::path out = dir / "out";
  const Outcome o = RunAndInterrupt(job, out, sig, trigger);
  ASSERT_TRUE(o.signalled) << "gbcam must end by the signal (exit " << o.exitCode << "); stderr:\n" << o.stderrText;
  EXPECT_EQ(o.signal, sig);
  const std::string name = sig == SIGTERM ? "SIGTERM" : "SIGINT";
  EXPECT_NE(o.stderrText.find("gbcam: interrupted by " + name), std::string::npos) << o.stderrText;
  // The files there, and what stderr says finished.
  std::set<std::string> present;
  if (fs::exists(out)) {
    for (const auto& e : fs::directory_iterator(out)) present.insert(e.path().filename().string());
  }
  for (const std::string& f : present) EXPECT_EQ(f.find(".tmp-"), std::string::npos) << "temporary file left: " << f;
  EXPECT_EQ(present.count("report.json"), 0u) << "the run finished before the signal: the test proves nothing";
  std::set<std::string> finished;
  const size_t at = o.stderrText.find("finished: ");
  if (at != std::string::npos) {
    std::istringstream list(o.stderrText.substr(at + 10, o.stderrText.find('\n', at) - at - 10));
    std::string item;
    while (std::getline(list, item, ',')) {
      while (!item.empty() && item.front() == ' ') item.erase(0, 1);
      finished.insert(fs::path(item).filename().string());
    }
  } else {
    EXPECT_NE(o.stderrText.find("no output finished"), std::string::npos) << o.stderrText;
  }
  EXPECT_EQ(finished, present) << "stderr names exactly the finished files:\n" << o.stderrText;
  if (!trigger.empty()) {
    EXPECT_TRUE(present.count(trigger)) << "the trigger file was written before the signal";
  }
  // Whole files: each program reads back strictly, to its program end.
  for (const std::string& f : present) {
    if (fs::path(f).extension() != ".ngc") continue;
    auto r = postproc::ReadGcode(Slurp(out / f), f);
    ASSERT_TRUE(r.ok()) << f << ": " << r.status().ToString();
    EXPECT_TRUE(r->programEnd) << f << " ends without M30: cut short";
  }
  fs::remove_all(dir);
}

}  // namespace

TEST(Interrupt, SigtermMidRunLeavesNoPartialFile) { CheckNothingLost(SIGTERM, "01-a.ngc"); }
TEST(Interrupt, SigintMidRunLeavesNoPartialFile) { CheckNothingLost(SIGINT, "01-a-stock.exr"); }
TEST(Interrupt, SigtermBeforeAnyOutputSaysNothingFinished) { CheckNothingLost(SIGTERM, ""); }
