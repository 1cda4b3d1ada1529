// What every benchmark shares: agreement checks that stop a run from reporting a time, and a
// markdown reporter, so each benchmark prints its own section of bench/RESULTS.md (bench/run.sh
// adds the header and concatenates). No number is ever written by hand: every figure in a
// table comes from the run that prints it.
//
// Checks: bench::Check(state, ok, what) fails the benchmark (Google Benchmark's SkipWithError:
// no time is reported for it) and marks the process failed; bench::Check(ok, what) does the same
// for plain-main benchmarks. bench::ExitCode() is non-zero after any failure, so run.sh stops.
#pragma once

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace bench {

inline bool& FailedFlag() {
  static bool failed = false;
  return failed;
}

inline bool Check(bool ok, const std::string& what) {
  if (!ok) {
    std::fprintf(stderr, "bench: disagreement with the reference: %s\n", what.c_str());
    FailedFlag() = true;
  }
  return ok;
}

inline bool Check(benchmark::State& st, bool ok, const std::string& what) {
  if (!Check(ok, what)) st.SkipWithError(("disagrees with its reference: " + what).c_str());
  return ok;
}

inline int ExitCode() { return FailedFlag() ? 1 : 0; }

// A markdown table of every run: name, iterations, real time per iteration (ms) and each
// counter, then optional ratio tables (baseline time / method time for runs whose names differ
// only in the prefix).
class MarkdownReporter : public benchmark::BenchmarkReporter {
 public:
  MarkdownReporter(std::string title, std::string about) : title_(std::move(title)), about_(std::move(about)) {}

  // Adds a table of time(baseline) / time(method) for each run "method/ARGS" with a
  // "baseline/ARGS".
  void AddRatio(std::string method, std::string baseline) { ratios_.emplace_back(std::move(method), std::move(baseline)); }

  bool ReportContext(const Context&) override { return true; }

  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      Row row;
      row.name = r.benchmark_name();
      row.error = r.error_occurred ? r.error_message : "";
      row.iterations = r.iterations;
      row.ms = r.iterations > 0 ? r.GetAdjustedRealTime() * Scale(r.time_unit) : NAN;
      for (const auto& [k, c] : r.counters) {
        row.counters[k] = c.value;
        if (seen_.insert(k).second) counterNames_.push_back(k);
      }
      rows_.push_back(row);
    }
  }

  void Finalize() override {
    std::printf("## %s\n\n%s\n\n", title_.c_str(), about_.c_str());
    std::printf("| benchmark | iterations | ms | ");
    for (const auto& k : counterNames_) std::printf("%s | ", k.c_str());
    std::printf("\n|---|---:|---:|");
    for (size_t k = 0; k < counterNames_.size(); ++k) std::printf("---:|");
    std::printf("\n");
    for (const Row& r : rows_) {
      if (!r.error.empty()) {
        std::printf("| %s | FAILED: %s |\n", r.name.c_str(), r.error.c_str());
        continue;
      }
      std::printf("| %s | %lld | %s | ", r.name.c_str(), static_cast<long long>(r.iterations), Num(r.ms).c_str());
      for (const auto& k : counterNames_) {
        auto it = r.counters.find(k);
        std::printf("%s | ", it == r.counters.end() ? "" : Num(it->second).c_str());
      }
      std::printf("\n");
    }
    for (const auto& [method, base] : ratios_) {
      std::printf("\nSpeed-up of `%s` over `%s` (same arguments, same run):\n\n", method.c_str(), base.c_str());
      std::printf("| arguments | %s ms | %s ms | speed-up |\n|---|---:|---:|---:|\n", method.c_str(), base.c_str());
      for (const Row& a : rows_) {
        if (a.name.rfind(method + "/", 0) != 0 || !a.error.empty()) continue;
        const std::string args = a.name.substr(method.size());
        for (const Row& b : rows_)
          if (b.name == base + args && b.error.empty())
            std::printf("| %s | %s | %s | %sx |\n", args.substr(1).c_str(), Num(a.ms).c_str(), Num(b.ms).c_str(),
                        Num(b.ms / a.ms).c_str());
      }
    }
    std::printf("\n");
    std::fflush(stdout);
  }

 private:
  struct Row {
    std::string name, error;
    int64_t iterations = 0;
    double ms = NAN;
    std::map<std::string, double> counters;
  };

  static double Scale(benchmark::TimeUnit u) {
    switch (u) {
      case benchmark::kNanosecond: return 1e-6;
      case benchmark::kMicrosecond: return 1e-3;
      case benchmark::kMillisecond: return 1;
      case benchmark::kSecond: return 1e3;
    }
    return 1;
  }

  // Four significant digits, fixed notation for ordinary magnitudes.
  static std::string Num(double v) {
    char buf[64];
    if (std::isnan(v)) return "-";
    if (v == 0) return "0";
    const double a = std::fabs(v);
    if (a >= 1e-3 && a < 1e7)
      std::snprintf(buf, sizeof buf, "%.*f", a >= 1000 ? 0 : a >= 100 ? 1 : a >= 10 ? 2 : a >= 1 ? 3 : 4, v);
    else
      std::snprintf(buf, sizeof buf, "%.3e", v);
    return buf;
  }

  std::string title_, about_;
  std::vector<std::pair<std::string, std::string>> ratios_;
  std::vector<Row> rows_;
  std::vector<std::string> counterNames_;
  std::set<std::string> seen_;
};

// main() of a Google Benchmark binary: the runs as one markdown section on stdout; exit 1 when a
// check failed.
inline int Main(int argc, char** argv, MarkdownReporter& reporter) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return ExitCode();
}

}  // namespace bench
