// The demo's last step: the program it wrote streamed into the simulated grbl controller.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "machines/link.h"
#include "machines/sim/grbl_sim.h"
#include "machines/streamer.h"
#include "machines_cmds.h"
#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"
#include "jobs/send_program.h"

namespace app {

int Fail(const std::string& message);

int StreamDemoProgram(const std::string& outDir, const std::string& programPath, const std::string& dialect) {
  // The simulator speaks grbl: a program for another controller is posted for grbl first, as
  // `gbcam post --dialect grbl` would.
  std::string path = programPath;
  if (dialect != "grbl") {
    auto text = gbuf::ReadFileBytes(programPath);
    if (!text) return Fail(text.status().ToString());
    postproc::ReaderOptions ro;
    ro.dialect = postproc::FindDialect(dialect);
    auto read = postproc::ReadGcode(*text, programPath, ro);
    if (!read) return Fail(read.status().ToString());
    postproc::PostOptions po;
    po.headerComments = {"gbcam demo, posted for grbl to stream into the simulated controller"};
    auto prog = postproc::WriteProgram(read->toolpath, *postproc::FindDialect("grbl"), po);
    if (!prog) return Fail(prog.status().ToString());
    path = (std::filesystem::path(outDir) / "program-grbl.nc").string();
    if (auto s = gbuf::WriteFileAtomic(path, prog->Text()); !s.ok()) return Fail(s.ToString());
  }
  auto sp = jobs::LoadSendProgram(path, "grbl", std::nullopt);
  if (!sp) return Fail(sp.status().ToString());
  // A pty in the output folder; the machine's clock runs 200x real time so the demo stays short
  // (the wire keeps its 115 200 baud in machine time).
  machines::sim::GrblSimConfig cfg;
  cfg.timeScale = 200;
  cfg.statusMask = 3;
  machines::sim::GrblServer server(cfg, {});
  const std::string ptyLink = (std::filesystem::path(outDir) / "grbl.pty").string();
  if (auto s = server.OpenPty(ptyLink); !s.ok()) return Fail(s.ToString());
  server.Start();
  auto link = machines::OpenSerial(ptyLink, machines::SerialOptions{});
  if (!link) {
    server.Stop();
    return Fail(link.status().ToString());
  }
  machines::StreamOptions o;
  o.lineSeconds = sp->lineSeconds;
  o.lineBlocks = sp->lineBlocks;
  o.programVerified = sp->readOk;
  o.resumePauses = true;  // the tool change's M0: nobody stands at the simulated machine
  machines::Streamer streamer;
  const auto t0 = std::chrono::steady_clock::now();
  const machines::StreamResult r = streamer.Stream(**link, sp->program, path, o);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  (*link)->Close();
  server.Stop();
  std::error_code ec;
  std::filesystem::remove(ptyLink, ec);
  const auto st = server.Stats();
  const auto executed = server.ExecutedLines();
  const bool same = executed == sp->program.lines;
  if (!r.status.ok()) return Fail("streaming the demo program into the simulated controller: " + r.status.ToString());
  std::printf("stream    %s -> simulated grbl %s on a pty at 115200 baud: %lld lines acknowledged, %zu executed%s; "
              "machine time %s s (model %s s), %s s real at x%g; at most %d of 127 RX bytes in flight, planner starved %lld times\n",
              path.c_str(), r.firmware.c_str(), static_cast<long long>(r.linesAcked), executed.size(),
              same ? " (the executed-line log equals the program)" : " (THE EXECUTED-LINE LOG DIFFERS FROM THE PROGRAM)",
              gbuf::FormatFixed(st.virtualS, 1).c_str(), gbuf::FormatFixed(sp->plannedS, 1).c_str(),
              gbuf::FormatFixed(wall, 1).c_str(), cfg.timeScale, r.maxBytesInFlight, static_cast<long long>(st.starvations));
  return same ? 0 : 1;
}

}  // namespace app
