// Issue 26 through the command line: progress under a pty (a bar with rate and ETA; nothing with
// --quiet), --json against report.json, report.html in headless Chromium (no console error, every
// picture decoded, a screenshot that shows them), and the key reference against the readers.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "../chromium.h"
#include "../peers.h"
#include "gbuf/raster.h"
#include "jobs/job.h"
#include "jobs/runner.h"
#include "render/scene_io.h"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Out {
  int status = -1;
  std::string out, err;
};

Out Sh(const std::string& cmd, const fs::path& dir) {
  const fs::path o = dir / "sh.out", e = dir / "sh.err";
  const int st = std::system((cmd + " >" + o.string() + " 2>" + e.string() + " </dev/null").c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, Slurp(o), Slurp(e)};
}

// Runs ARGS of gbcam on a pseudo-terminal (python3's pty module: stdin, stdout and stderr are the
// terminal, as in an interactive shell) and returns everything the terminal received.
Out OnPty(const std::string& args, const fs::path& dir) {
  const fs::path py = dir / "pty_run.py";
  std::ofstream(py) << "import os, pty, sys\n"
                       "pid, fd = pty.fork()\n"
                       "if pid == 0:\n"
                       "    os.execv(sys.argv[1], sys.argv[1:])\n"
                       "out = b''\n"
                       "while True:\n"
                       "    try:\n"
                       "        b = os.read(fd, 65536)\n"
                       "    except OSError:\n"
                       "        break\n"
                       "    if not b:\n"
                       "        break\n"
                       "    out += b\n"
                       "_, st = os.waitpid(pid, 0)\n"
                       "sys.stdout.buffer.write(out)\n"
                       "sys.exit(os.waitstatus_to_exitcode(st))\n";
  return Sh("timeout 120 python3 " + py.string() + " " + GBCAM_BIN + " " + args, dir);
}

// A two-operation job on the chamfer sample at a coarse pitch: a few seconds.
fs::path Job(const fs::path& dir) {
  fs::create_directories(dir);
  fs::copy_file(PROJECT_SOURCE "/samples/chamfer/chamfer.toml", dir / "chamfer.toml", fs::copy_options::overwrite_existing);
  std::ofstream(dir / "job.toml") << "[job]\npart = \"chamfer.toml\"\npitch = 0.25\nverify_pitch = 0.1\n"
                                     "[stock]\nmargin = 0\nabove = 0.5\n"
                                     "[[operation]]\nname = \"a\"\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = 2.0\n"
                                     "[[operation]]\nname = \"b\"\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = 1.0\n";
  return dir / "job.toml";
}

fs::path Dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("gbcam-report-test-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(Progress, OnATerminalABarWithRateAndEtaAndNothingWithQuiet) {
  const fs::path d = Dir("pty");
  const fs::path job = Job(d);
  const Out r = OnPty("mill " + job.string() + " --out " + (d / "out").string(), d);
  ASSERT_EQ(r.status, 0) << r.out;
  // The bar: redrawn in place (carriage return, erase line), with the step, its units, rate and ETA.
  EXPECT_NE(r.out.find("\r\033[K[gbcam] operation 1/2 a"), std::string::npos) << r.out;
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(\[#*\.*\] \d+/5 stages, [0-9.]+ stages/s, ETA \d+ s)"))) << r.out;
  EXPECT_NE(r.out.find("[gbcam] operation 2/2 b"), std::string::npos);
  EXPECT_NE(r.out.find("drawing the part"), std::string::npos);
  const Out q = OnPty("mill " + job.string() + " --out " + (d / "outq").string() + " --quiet", d);
  ASSERT_EQ(q.status, 0) << q.out;
  EXPECT_EQ(q.out.find("[gbcam]"), std::string::npos) << "--quiet printed progress:\n" << q.out;
  EXPECT_NE(q.out.find("op 1"), std::string::npos) << "the summary still goes to stdout";
  fs::remove_all(d);
}

// Ctrl-C during a job: the first SIGINT lets the runner stop at the next stage boundary of the
// operation under way; the process then ends by SIGINT (as a shell expects), says which
// operation it stopped in and which finished, and leaves no file (a job's outputs are written
// once every operation ran).
TEST(Progress, CtrlCStopsBetweenStagesAndSaysWhatFinished) {
  const fs::path d = Dir("ctrlc");
  fs::copy_file(PROJECT_SOURCE "/samples/chamfer/chamfer.toml", d / "chamfer.toml", fs::copy_options::overwrite_existing);
  // Three operations of about a second each at this pitch.
  std::ofstream(d / "job.toml") << "[job]\npart = \"chamfer.toml\"\npitch = 0.1\nverify_pitch = 0.05\n[stock]\nmargin = 0\nabove = 0.5\n"
                                   "[[operation]]\nname = \"a\"\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = 0.5\n"
                                   "[[operation]]\nname = \"b\"\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = 0.4\n"
                                   "[[operation]]\nname = \"c\"\nstrategy = \"raster\"\ntool = \"ball:4\"\nstepover = 0.3\n";
  const fs::path err = d / "err.txt", out = d / "out";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 2);
    const int nul = ::open("/dev/null", O_WRONLY);
    ::dup2(nul, 1);
    ::execl(GBCAM_BIN, GBCAM_BIN, "mill", (d / "job.toml").c_str(), "--out", out.c_str(), "--verbose", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  int status = 0;
  bool ended = false;
  // --verbose: each stage's time, so the first operation's verification says it has finished.
  while (Slurp(err).find("[gbcam]   verify ") == std::string::npos && elapsed() < 60) {
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      ended = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_FALSE(ended) << "the job ended before the signal: " << Slurp(err);
  ::kill(pid, SIGINT);
  while (::waitpid(pid, &status, WNOHANG) != pid) {
    if (elapsed() > 90) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      FAIL() << "gbcam did not stop after Ctrl-C";
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const std::string text = Slurp(err);
  ASSERT_TRUE(WIFSIGNALED(status)) << text;
  EXPECT_EQ(WTERMSIG(status), SIGINT);
  EXPECT_NE(text.find("gbcam: stopping at the next tile, move or operation boundary"), std::string::npos) << text;
  EXPECT_NE(text.find("stopped by the user"), std::string::npos) << text;
  EXPECT_TRUE(std::regex_search(text, std::regex(R"(of operation ([23]) \((b|c)\); operations finished before it: a(, b)?\n)"))) << text;
  EXPECT_NE(text.find("gbcam: interrupted by SIGINT; no output finished"), std::string::npos) << text;
  EXPECT_EQ(text.find("[gbcam] drawing"), std::string::npos) << "it went on after Ctrl-C:\n" << text;
  size_t files = 0;
  if (fs::exists(out))
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(out)) ++files;
  EXPECT_EQ(files, 0u);
  fs::remove_all(d);
}

// The same job with --json, not on a terminal: plain progress lines on stderr, and stdout is one
// JSON object equal to report.json plus the command's exit fields. The output folder is kept for
// the Chromium test below.
const fs::path& JsonRunDir() {
  static const fs::path d = [] {
    const fs::path dd = Dir("json");
    Job(dd);
    return dd;
  }();
  return d;
}

TEST(Json, StdoutIsTheReportAndProgressIsPlainLines) {
  const fs::path d = JsonRunDir();
  const Out r = Sh(std::string(GBCAM_BIN) + " mill " + (d / "job.toml").string() + " --json --out " + (d / "out").string(), d);
  ASSERT_EQ(r.status, 0) << r.err;
  // Not a terminal: plain lines for the steps longer than a second (the drawings take a few
  // seconds; these operations a fraction of one), no carriage returns.
  EXPECT_TRUE(std::regex_search(r.err, std::regex(R"((^|\n)\[gbcam\] drawing the part[^\n]*: done in [0-9.]+ s\n)"))) << r.err;
  for (const std::string& line : {std::string("[gbcam] operation 1/2 a"), std::string("[gbcam] operation 2/2 b")})
    if (const size_t at = r.err.find(line); at != std::string::npos) {
      EXPECT_NE(r.err.find(": done in ", at), std::string::npos) << "a step's line only when it lasted a second:\n" << r.err;
    }
  EXPECT_EQ(r.err.find('\r'), std::string::npos);
  // The summary for people went to stderr too.
  EXPECT_NE(r.err.find("op 1"), std::string::npos);
  Json out = Json::parse(r.out, nullptr, false);
  ASSERT_FALSE(out.is_discarded()) << "stdout is not JSON:\n" << r.out.substr(0, 400);
  EXPECT_EQ(out["command"], "mill");
  EXPECT_EQ(out["exit_code"], 0);
  EXPECT_EQ(out["exit"], "ok");
  EXPECT_TRUE(out["error"].is_null());
  const Json report = Json::parse(Slurp(d / "out" / "report.json"));
  for (const char* k : {"command", "exit_code", "exit", "error"}) {
    EXPECT_FALSE(report.contains(k)) << k;
    out.erase(k);
  }
  EXPECT_EQ(out, report) << "stdout differs from report.json";
  EXPECT_TRUE(report["outputs"].contains("report_html"));

  // A command without a report: its lines and exit status; a failure names its code.
  const Out bad = Sh(std::string(GBCAM_BIN) + " cl " + (d / "missing.stl").string() + " --tool ball:6 --pitch 1 --out x.exr --json", d);
  EXPECT_EQ(bad.status, 1);
  const Json b = Json::parse(bad.out, nullptr, false);
  ASSERT_FALSE(b.is_discarded()) << bad.out;
  EXPECT_EQ(b["exit_code"], 1);
  EXPECT_EQ(b["exit"], "failed");
  EXPECT_EQ(b["error"]["code"], "file_open");
  EXPECT_NE(b["error"]["message"].get<std::string>().find("missing.stl"), std::string::npos);
  // A command line that does not parse: exit 2, and still JSON.
  const Out usage = Sh(std::string(GBCAM_BIN) + " mill --no-such-flag --json", d);
  EXPECT_EQ(usage.status, 2);
  const Json u = Json::parse(usage.out, nullptr, false);
  ASSERT_FALSE(u.is_discarded()) << usage.out;
  EXPECT_EQ(u["exit"], "usage");
  // gbcam errors documents each exit status it can return.
  const Out e = Sh(std::string(GBCAM_BIN) + " errors", d);
  for (const char* s : {"\n0     ok", "\n1     failed", "\n2     usage", "\n3     verification_failed", "\n4     stopped", "\n130   interrupted"})
    EXPECT_NE(e.out.find(s), std::string::npos) << s;
}

TEST(ReportHtml, OpensInChromiumWithNoConsoleErrorAndShowsThePictures) {
  const std::string chromium = GBCAM_CHROMIUM;
  GBCAM_NEED_PEER(!chromium.empty(), "chromium (scripts/setup.sh --test)");
  const fs::path d = JsonRunDir();
  const fs::path html = d / "out" / "report.html";
  if (!fs::exists(html)) {
    const Out r = Sh(std::string(GBCAM_BIN) + " mill " + (d / "job.toml").string() + " --quiet --out " + (d / "out").string(), d);
    ASSERT_EQ(r.status, 0) << r.err;
  }
  const std::string page = Slurp(html);
  // Self-contained: nothing fetched (no src or href to a file or the network).
  EXPECT_EQ(page.find("src=\"http"), std::string::npos);
  EXPECT_EQ(page.find("href="), std::string::npos);
  EXPECT_EQ(page.find("src=\"file"), std::string::npos);
  size_t pictures = 0;
  for (size_t at = page.find("src=\"data:image/png;base64,"); at != std::string::npos; at = page.find("src=\"data:image/png;base64,", at + 1))
    ++pictures;
  EXPECT_GE(pictures, 5u);
  for (const char* s : {"Load and feed along the program", "Time per operation", "Deviation", "<svg", "Tools", "ball:6", "passed"})
    EXPECT_NE(page.find(s), std::string::npos) << s;
  const std::string profile = (d / "profile").string();
  const fs::path shot = d / "report.png";
  const Out s = Sh(HeadlessChromium(chromium, profile, "--enable-logging=stderr --v=0 --virtual-time-budget=5000 --screenshot=" + shot.string() +
                                                           " --window-size=1280,2400 file://" + html.string()), d);
  ASSERT_EQ(s.status, 0) << s.err;
  // A script error or a failed load is logged as CONSOLE or as an uncaught error.
  EXPECT_EQ(s.err.find("CONSOLE"), std::string::npos) << s.err;
  EXPECT_EQ(s.err.find("Uncaught"), std::string::npos) << s.err;
  // The page's own count of decoded pictures, after load.
  const Out dom = Sh(HeadlessChromium(chromium, profile, "--virtual-time-budget=5000 --dump-dom file://" + html.string()), d);
  ASSERT_EQ(dom.status, 0) << dom.err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(dom.out, m, std::regex(R"(pictures: (\d+) of (\d+) shown)"))) << dom.out.substr(0, 2000);
  EXPECT_EQ(m[1].str(), m[2].str()) << "a picture did not decode";
  EXPECT_EQ(std::stoul(m[2].str()), pictures);
  // The screenshot shows them: the deviation pictures' colours (saturated reds and blues, the
  // pictures' dark background) cover a good part of the page, which is otherwise white and text.
  std::vector<uint8_t> rgb;
  int w = 0, h = 0;
  ASSERT_TRUE(ReadRgb(shot.string(), rgb, w, h));
  int64_t picturePx = 0;
  for (size_t k = 0; k < static_cast<size_t>(w) * h; ++k) {
    const int r = rgb[3 * k], g = rgb[3 * k + 1], b = rgb[3 * k + 2];
    const int mx = std::max({r, g, b}), mn = std::min({r, g, b});
    picturePx += (mx - mn > 60) || (mx < 70);  // coloured or the pictures' dark background
  }
  std::printf("report.html screenshot %d x %d: %lld picture-like pixels (%.1f%%)\n", w, h, static_cast<long long>(picturePx),
              100.0 * static_cast<double>(picturePx) / (static_cast<double>(w) * h));
  EXPECT_GT(static_cast<double>(picturePx), 0.03 * w * h);
}

// Deviation along the normal against closed forms: a machined surface d above a plane tilted by
// alpha lies d cos(alpha) off it; leftover standing against a wall is as thick as it is wide.
TEST(NormalDeviation, PlaneAndWallAgainstClosedForms) {
  const double h = 0.05;
  const gbuf::Grid g{-2, -1, h, 80, 40};
  const double alpha = 30 * M_PI / 180, d = 0.2;
  gbuf::Raster<double> part(g, 0.0), stock(g, 0.0), vert(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      part.at(i, j) = g.cx(i) * std::tan(alpha);
      stock.at(i, j) = part.at(i, j) + d;
      vert.at(i, j) = d;
    }
  jobs::NormalDeviationStats st;
  const gbuf::Raster<double> n = jobs::NormalDeviation(vert, stock, part, 8, &st);
  // The samples of a plane, joined into triangles, are the plane: exact up to rounding (a few
  // ulps of the coordinates, ~1e-15 mm; 1e-9 leaves room and still fails any sampling error,
  // which here would be ~1e-3).
  const double exact = d * std::cos(alpha), tol = 1e-9;
  const int mid = g.nx / 2;
  // Away from the grid's edge (where the foot point's samples lie outside it), every pixel.
  for (int j = 10; j < g.ny - 10; ++j)
    for (int i = 10; i < g.nx - 10; ++i) ASSERT_NEAR(n.at(i, j), exact, tol) << i << "," << j;
  EXPECT_NEAR(n.at(mid, g.ny / 2), exact, tol);
  EXPECT_GT(d - n.at(mid, g.ny / 2), 0.02) << "the vertical figure, not the normal one";
  EXPECT_EQ(st.cappedPixels, 0);
  EXPECT_EQ(st.pixels, static_cast<int64_t>(g.nx) * g.ny);
  // A gouge: the sign follows the vertical deviation.
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) stock.at(i, j) = part.at(i, j) - d, vert.at(i, j) = -d;
  const gbuf::Raster<double> ng = jobs::NormalDeviation(vert, stock, part, 8, &st);
  EXPECT_NEAR(ng.at(mid, g.ny / 2), -exact, tol);
  EXPECT_LT(st.maxGougeMm, -exact + tol);
  EXPECT_GE(st.maxGougeMm, -d) << "never beyond the vertical gouge";
  // A 10 mm wall at x = 0 (part 10 high for x < 0, 0 beyond) with 0.15 mm left standing against
  // it: the machined top at x in (0, 0.15) is 10 above the floor vertically, x off the wall along
  // its normal (the sampled wall is a facet across the pitch between two samples: within h / 2).
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.cx(i);
      part.at(i, j) = x < 0 ? 10 : 0;
      stock.at(i, j) = x < 0.15 ? 10 : 0;
      vert.at(i, j) = stock.at(i, j) - part.at(i, j);
    }
  const gbuf::Raster<double> nw = jobs::NormalDeviation(vert, stock, part, 8, &st);
  for (int i = 0; i < g.nx; ++i) {
    const double x = g.cx(i);
    if (x > 0 && x < 0.15) {
      EXPECT_DOUBLE_EQ(vert.at(i, 5), 10.0);
      EXPECT_NEAR(nw.at(i, 5), x, h / 2 + 1e-12) << x;
    }
  }
  EXPECT_LE(st.maxLeftoverMm, 0.15 + h / 2);
}

// The key reference: generated from the readers' tables, equal to docs/keys.md, and every key it
// lists is one the readers accept, in the range it gives.
TEST(Keys, ReferenceIsTheReadersOwnList) {
  const fs::path d = Dir("keys");
  const Out r = Sh(std::string(GBCAM_BIN) + " keys", d);
  ASSERT_EQ(r.status, 0);
  EXPECT_EQ(r.out, Slurp(PROJECT_SOURCE "/docs/keys.md")) << "docs/keys.md is stale: gbcam keys --out docs/keys.md";
  for (const auto& k : jobs::JobKeys()) EXPECT_NE(r.out.find("| `" + k.key + "` |"), std::string::npos) << k.key;
  for (const auto& k : render::SceneKeys()) EXPECT_NE(r.out.find("| `" + k.key + "` |"), std::string::npos) << k.key;

  // Job keys: a tiny part so every parse is quick.
  std::ofstream(d / "p.stl") << "solid p\nfacet normal 0 0 1\nouter loop\nvertex 0 0 1\nvertex 10 0 1\nvertex 0 10 1\nendloop\nendfacet\n"
                                "facet normal 0 0 1\nouter loop\nvertex 10 0 1\nvertex 10 10 1\nvertex 0 10 1\nendloop\nendfacet\nendsolid p\n";
  const std::string path = (d / "job.toml").string();
  auto parse = [&](const std::string& table, const std::string& line) {
    std::string t = "[job]\npart = \"p.stl\"\n" + std::string(table == "job" ? line + "\n" : "") + "[stock]\n" +
                    (table == "stock" ? line + "\n" : "") + (table == "setup" ? "[setup]\n" + line + "\n" : "") +
                    "[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\n" + (table == "operation" ? line + "\n" : "");
    if (table == "job" && line.rfind("part =", 0) == 0) t = "[job]\n" + line + "\n[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\n";
    if (table == "operation" && (line.rfind("strategy", 0) == 0 || line.rfind("tool =", 0) == 0))
      t = "[job]\npart = \"p.stl\"\n[[operation]]\n" + line + "\n" + (line.rfind("strategy", 0) == 0 ? "tool = \"ball:6\"\n" : "strategy = \"raster\"\n");
    auto j = jobs::ParseJob(t, path, "");
    return j.ok() ? std::string() : j.status().message();
  };
  // A value of the documented kind for each key (its range's first word, its lower bound).
  const std::regex numRange(R"(^\[([-+0-9.e]+), ([-+0-9.e]+)\]$)");
  for (const auto& k : jobs::JobKeys()) {
    std::string value;
    std::smatch m;
    const bool numeric = std::regex_match(k.range, m, numRange);
    if (k.key == "box") value = "[0, 0, 0, 10, 10, 2]";
    else if (k.key == "part") value = "\"p.stl\"";
    else if (k.key == "tool") value = "\"ball:6\"";
    else if (k.key == "machine") value = "\"generic\"";
    else if (k.key == "tool_library") value = "\"" PROJECT_SOURCE "/samples/tools/library.toml\"";
    else if (k.key == "stepover") value = "1";
    else if (k.key == "iso") value = "0.5";
    else if (numeric) value = m[1].str();
    else if (k.range.find("true") != std::string::npos) value = "true";
    else value = "\"" + k.range.substr(0, k.range.find_first_of(" |")) + "\"";
    if (k.key == "dialect" || k.key == "name") value = "\"linuxcnc\"";
    // Keys whose range is a shape, not a word or an interval: a value of that shape.
    if (k.key == "leave_tolerance") value = "0.05";
    if (k.key == "z_range") value = "[0, 5]";
    if (k.key == "polygon") value = "[[0, 0], [10, 0], [0, 10]]";
    if (k.key == "path") value = "[[0, 0], [5, 5]]";
    const std::string err = parse(k.table, k.key + " = " + value);
    EXPECT_EQ(err.find("unknown key"), std::string::npos) << k.table << "." << k.key << " = " << value << ": " << err;
    EXPECT_EQ(err.find("'" + k.key + "' must"), std::string::npos) << k.table << "." << k.key << " = " << value << ": " << err;
    if (numeric) {
      // The documented bounds are the reader's: each accepted, and just beyond refused.
      const double lo = std::stod(m[1].str()), hi = std::stod(m[2].str());
      const double eps = 1e-3 * std::max(1.0, hi - lo);
      std::ostringstream hiS, below, above;
      hiS.precision(17), below.precision(17), above.precision(17);
      hiS << hi, below << lo - eps, above << hi + eps;
      EXPECT_EQ(parse(k.table, k.key + " = " + hiS.str()).find("'" + k.key + "' must"), std::string::npos) << k.key << " at " << hi;
      EXPECT_NE(parse(k.table, k.key + " = " + below.str()).find("'" + k.key + "' must be a number in"), std::string::npos)
          << k.key << " below " << lo;
      EXPECT_NE(parse(k.table, k.key + " = " + above.str()).find("'" + k.key + "' must be a number in"), std::string::npos)
          << k.key << " above " << hi;
    }
  }
  EXPECT_NE(parse("job", "no_such_key = 1").find("unknown key 'no_such_key'"), std::string::npos);
  EXPECT_NE(parse("operation", "no_such_key = 1").find("unknown key 'no_such_key'"), std::string::npos);

  // Scene keys: each table's unknown-key message lists exactly the schema's keys, and each listed
  // key is read (a value of the wrong kind is refused with the key named, not as unknown).
  // Each table as key -> value, the tested key set (or overriding the base's) before writing.
  using Table = std::vector<std::pair<std::string, std::string>>;
  const std::map<std::string, Table> base = {
      {"scene", {}},
      {"render", {}},
      {"camera", {{"eye", "[0, -5, 2]"}, {"target", "[0, 0, 0]"}, {"fov_deg", "40"}, {"resolution", "[8, 8]"}}},
      {"object", {{"vertices", "[[0, 0, 0], [1, 0, 0], [0, 1, 0]]"}, {"triangles", "[[0, 1, 2]]"}}},
      {"transform", {}},
      {"light point", {{"type", "\"point\""}, {"position", "[0, 0, 5]"}, {"intensity", "1"}}},
      {"light linear", {{"type", "\"linear\""}, {"a", "[0, 0, 5]"}, {"b", "[1, 0, 5]"}, {"intensity", "1"}}},
      {"light area", {{"type", "\"area\""}, {"vertices", "[[0, 0, 5], [1, 0, 5], [0, 1, 5]]"}, {"radiance", "1"}}}};
  auto scene = [&](const std::string& table, const std::string& key, const std::string& value) {
    auto text = [&](const std::string& t) {
      Table rows = base.at(t);
      if (t == table) {
        bool set = false;
        for (auto& [k, v] : rows)
          if (k == key) v = value, set = true;
        if (!set) rows.emplace_back(key, value);
      }
      std::string o;
      for (const auto& [k, v] : rows) o += k + " = " + v + "\n";
      return o;
    };
    std::string doc = text("scene") + "[render]\n" + text("render") + "[camera]\n" + text("camera") + "[[object]]\n" + text("object");
    if (table == "transform") doc += "transform = { " + key + " = " + value + " }\n";
    doc += "[[light]]\n" + text(table.rfind("light", 0) == 0 ? table : "light point");
    auto s = render::ParseScene(doc, "scene.toml", d.string());
    return s.ok() ? std::string() : s.status().message();
  };
  std::set<std::string> tables;
  for (const auto& k : render::SceneKeys()) tables.insert(k.table);
  for (const std::string& t : tables) {
    std::set<std::string> listed, schema;
    for (const auto& k : render::SceneKeys())
      if (k.table == t) schema.insert(k.key);
    const std::string err = scene(t, "no_such_key", "1");
    const size_t at = err.find("(known: ");
    ASSERT_NE(at, std::string::npos) << t << ": " << err;
    std::istringstream list(err.substr(at + 8, err.find(')', at) - at - 8));
    std::string item;
    while (std::getline(list, item, ',')) {
      while (!item.empty() && item.front() == ' ') item.erase(0, 1);
      listed.insert(item);
    }
    EXPECT_EQ(listed, schema) << t;
  }
  for (const auto& k : render::SceneKeys()) {
    if (k.table == "scene") continue;  // the tables themselves: [render] = 1 is refused as not a table
    // A table value fits no scene key but an object's transform (which takes no string): a key
    // the reader reads is refused by name.
    const std::string err = scene(k.table, k.key, k.key == "transform" ? "\"x\"" : "{ bogus = 1 }");
    EXPECT_FALSE(err.empty()) << k.table << "." << k.key << " took a table";
    EXPECT_EQ(err.find("unknown key"), std::string::npos) << k.table << "." << k.key << ": " << err;
    EXPECT_NE(err.find(k.key), std::string::npos) << k.table << "." << k.key << ": " << err;
  }
  fs::remove_all(d);
}

}  // namespace
