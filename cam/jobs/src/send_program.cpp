#include "jobs/send_program.h"

#include "cam/cycle_time.h"
#include "gbuf/file_io.h"
#include "jobs/runner.h"
#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"

namespace jobs {

gbuf::Expected<SendProgram> LoadSendProgram(const std::string& path, const std::string& dialect,
                                            const std::optional<postproc::Machine>& machine) {
  auto bytes = gbuf::ReadFileBytes(path);
  if (!bytes) return bytes.status();
  SendProgram sp;
  sp.text = std::move(*bytes);
  // Lines as the reader numbers them: split at '\n', a final line end opens no extra line.
  size_t at = 0;
  while (at < sp.text.size()) {
    const size_t nl = sp.text.find('\n', at);
    std::string l = sp.text.substr(at, nl == std::string::npos ? std::string::npos : nl - at);
    if (!l.empty() && l.back() == '\r') l.pop_back();
    sp.program.lines.push_back(std::move(l));
    if (nl == std::string::npos) break;
    at = nl + 1;
  }
  if (sp.program.lines.empty()) return gbuf::Status(gbuf::ErrorCode::kEmptyFile, path + ": the program has no lines");
  const size_t n = sp.program.lines.size();
  sp.program.moveOfLine.assign(n, -1);
  sp.program.operationOfLine.assign(n, -1);
  postproc::ReaderOptions ro;
  ro.dialect = postproc::FindDialect(dialect);
  auto read = postproc::ReadGcode(sp.text, path, ro);
  if (!read) {
    sp.readError = read.status().ToString();
    sp.warnings.push_back("the program cannot be modelled (" + sp.readError +
                          "): it is sent as it is, without an ETA, and a stop names an earlier, safe line");
    return sp;
  }
  sp.readOk = true;
  for (const std::string& w : read->warnings) sp.warnings.push_back(path + ": " + w);
  const toolpath::Toolpath& tp = read->toolpath;
  const cam::CycleTime ct = cam::PlanCycleTime(tp, KinematicsOf(machine ? *machine : *postproc::FindMachine("generic")));
  sp.lineSeconds.assign(n, 0);
  sp.lineBlocks.assign(n, 0);
  sp.plannedS = ct.totalS;
  sp.program.operations = tp.operations().empty() ? std::vector<std::string>{} : tp.operations();
  for (size_t k = 0; k < tp.size(); ++k) {
    const int line = tp.line(k);
    if (line < 1 || static_cast<size_t>(line) > n) continue;
    const size_t i = static_cast<size_t>(line) - 1;
    if (sp.program.moveOfLine[i] < 0) sp.program.moveOfLine[i] = static_cast<int32_t>(k);
    if (k < ct.moveS.size()) sp.lineSeconds[i] += ct.moveS[k];
    if (k < ct.moveBlocks.size()) sp.lineBlocks[i] += ct.moveBlocks[k];
  }
  return sp;
}

}  // namespace jobs
