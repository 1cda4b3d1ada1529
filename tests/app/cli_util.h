// Running the gbcam binary as a user runs it, for the command-line tests: the command with its
// standard input closed, standard output captured and standard error read back from a file, and
// fresh folders for the outputs. Each test file names its own prefix, so files of tests running
// side by side (ctest -j) never meet; the process id keeps two runs of one test apart.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace clitest {

struct Result {
  int rc;  // the exit status, -1 when the command did not exit (a signal)
  std::string out, err;
};

inline std::string Slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// <temp>/<prefix>-<name>-<pid>, removed if it was there and not made: for a test that checks a
// command creates it (or, failing, leaves nothing).
inline std::filesystem::path FreshPath(const std::string& prefix, const std::string& name) {
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / (prefix + "-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  return d;
}

// The same folder, made empty.
inline std::filesystem::path TempDir(const std::string& prefix, const std::string& name) {
  const std::filesystem::path d = FreshPath(prefix, name);
  std::filesystem::create_directories(d);
  return d;
}

// Runs `program args` through the shell (args are shell words, quoted by the caller).
inline Result Run(const std::string& args, const std::string& program, const std::string& prefix) {
  const std::filesystem::path errFile =
      std::filesystem::temp_directory_path() / (prefix + "-stderr-" + std::to_string(::getpid()));
  const std::string cmd = program + " " + args + " 2>" + errFile.string() + " </dev/null";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return {-1, "", "popen failed: " + cmd};
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = ::pclose(p);
  Result r{WIFEXITED(st) ? WEXITSTATUS(st) : -1, out, Slurp(errFile)};
  std::filesystem::remove(errFile);
  return r;
}

}  // namespace clitest
