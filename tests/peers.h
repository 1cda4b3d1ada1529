// Tests that need an outside program or data: in CI (GBCAM_REQUIRE_PEERS) a missing peer fails
// the test; on a developer machine without it the test is skipped with the reason.
#pragma once

#include <gtest/gtest.h>

#include <string>

// A program path from CMake's find_program: empty, or "...-NOTFOUND", when it was not found.
inline bool PeerFound(const std::string& path) {
  return !path.empty() && path.find("NOTFOUND") == std::string::npos;
}

#ifdef GBCAM_PEERS_REQUIRED
#define GBCAM_NEED_PEER(available, what) \
  if (!(available)) FAIL() << "required test peer missing: " << (what)
#else
#define GBCAM_NEED_PEER(available, what) \
  if (!(available)) GTEST_SKIP() << "test peer missing: " << (what)
#endif
