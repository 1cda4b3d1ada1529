// What a job run leaves on disk (programs, pictures, stocks, report.json) and prints: app/ only
// writes what the runner returned (jobs/runner.h).
#pragma once

#include <string>

#include "gbuf/base/status.h"
#include "gbuf/image_ops.h"
#include "jobs/job.h"
#include "jobs/runner.h"
#include "jobs/verify.h"
#include "progress.h"

namespace app {


// Writes every output into `dir` (each through a temporary file and a rename) and lists them in
// `files` (role -> path). `wallS`: the run's wall time, for the report.
// The NPR drawings too (drawings_glue.h): `progress` (may be null) gets their stage line.
gbuf::Status WriteJobOutputs(const jobs::JobSpec& job, const jobs::JobResult& r, const std::string& dir, double wallS,
                             Outputs& files, Progress* progress = nullptr);

// Runs `job` and writes its outputs into `dir` (created): what `gbcam mill` does, for tests and
// embedding. `progress`: stage lines on stderr. `memLimitBytes`: the memory budget
// (jobs::RunOptions::memLimitBytes; 0: the default).
gbuf::Expected<jobs::JobResult> RunJobInto(const jobs::JobSpec& job, const std::string& dir, Outputs& files,
                                           bool progress = false, int64_t memLimitBytes = 0);

// The run in a few lines on stdout.
void PrintJobSummary(const jobs::JobSpec& job, const jobs::JobResult& r, const Outputs& files);

// The path written for `role`, or "".
std::string RoleOf(const Outputs& files, const std::string& role);

// "; N program stops (M0) and M optional stops (M1) wait for the operator, not timed", or "" when the
// program has none: the cycle time a summary prints says what it leaves out.
std::string StopsNote(const cam::CycleTime& t);

// report.json of a job run (report.cpp; the schema is in cam/jobs/REPORT.md).
std::string JobReportJson(const jobs::JobSpec& job, const jobs::JobResult& r, const Outputs& files, double wallS);

// The report a command wrote last (report.json's text), for --json: stdout then holds the same
// object plus "command" and "exit_code".
std::string& LastReportJson();

// The --json summary of a command (report.cpp): the report it wrote, if any, else its exit
// status, failure and printed lines; always "command" and "exit_code".
std::string CommandJson(const std::string& command, int exitCode, const std::string& printed);

// report.html of a job run (report_html.cpp): one self-contained page (pictures as data: URIs,
// plots as inline SVG) built from report.json's text and the run's per-move loads.
std::string JobReportHtml(const jobs::JobResult& r, const Outputs& files, const std::string& reportJson);

// report.json of `gbcam verify` (report.cpp).
std::string VerifyReportJson(const jobs::VerifyJob& job, const jobs::VerifyOutcome& out, const Outputs& files);

}  // namespace app
