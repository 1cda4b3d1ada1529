// CHECK macros for bugs (not for bad input: that gets a Status). They print both operands.
// GBUF_DCHECK* compile to nothing unless GBUF_DEBUG_CHECKS is defined (the sanitizer lane).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace gbuf::detail {

template <class A, class B>
[[noreturn]] void CheckFailed(const char* file, int line, const char* expr, const A& a,
                              const B& b) {
  std::ostringstream os;
  os << file << ":" << line << ": CHECK failed: " << expr << " (" << a << " vs " << b << ")";
  std::fprintf(stderr, "%s\n", os.str().c_str());
  std::abort();
}

[[noreturn]] inline void CheckFailed(const char* file, int line, const char* expr) {
  std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", file, line, expr);
  std::abort();
}

}  // namespace gbuf::detail

#define GBUF_CHECK(cond) \
  ((cond) ? (void)0 : ::gbuf::detail::CheckFailed(__FILE__, __LINE__, #cond))
#define GBUF_CHECK_OP(a, op, b)                                                            \
  (((a)op(b)) ? (void)0                                                                    \
              : ::gbuf::detail::CheckFailed(__FILE__, __LINE__, #a " " #op " " #b, (a), (b)))
#define GBUF_CHECK_LT(a, b) GBUF_CHECK_OP(a, <, b)
#define GBUF_CHECK_LE(a, b) GBUF_CHECK_OP(a, <=, b)
#define GBUF_CHECK_EQ(a, b) GBUF_CHECK_OP(a, ==, b)
#define GBUF_CHECK_GE(a, b) GBUF_CHECK_OP(a, >=, b)

#ifdef GBUF_DEBUG_CHECKS
#define GBUF_DCHECK(cond) GBUF_CHECK(cond)
#define GBUF_DCHECK_LT(a, b) GBUF_CHECK_LT(a, b)
#define GBUF_DCHECK_LE(a, b) GBUF_CHECK_LE(a, b)
#else
#define GBUF_DCHECK(cond) ((void)0)
#define GBUF_DCHECK_LT(a, b) ((void)0)
#define GBUF_DCHECK_LE(a, b) ((void)0)
#endif
