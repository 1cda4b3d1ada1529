// libFuzzer target for grbl's replies as the streamer reads them: any line through ParseReply
// (which never fails) and the strict status-report parser behind it. Any bytes must give a reply
// — no crash, no hang, no sanitizer report — and the two must agree: a line the strict parser
// accepts is a status reply with the same fields, every number it keeps finite and every count
// within what grbl can print; a "<...>" line it refuses is kOther, naming what is wrong.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "machines/grbl.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  const machines::Reply r = machines::ParseReply(line);
  machines::StatusReport s;
  const gbuf::Status st = machines::ParseStatusReport(line, s);
  if (st.ok()) {
    FUZZ_CHECK(r.kind == machines::ReplyKind::kStatus, "a status the strict parser takes is a status reply");
    FUZZ_CHECK(r.status.state == s.state && r.status.subState == s.subState, "the same state");
    for (int k = 0; k < 3; ++k) {
      FUZZ_CHECK(std::isfinite(s.pos[k]) && (!s.hasWco || std::isfinite(s.wco[k])), "finite positions");
      FUZZ_CHECK(r.status.pos[k] == s.pos[k], "the same position");
    }
    FUZZ_CHECK(!s.hasFeed || std::isfinite(s.feed), "a finite feed");
    FUZZ_CHECK(!s.hasBuffer || (s.plannerFree >= 0 && s.rxFree >= 0), "buffer counts are not negative");
    FUZZ_CHECK(!s.hasOverrides || (s.ovFeed >= 0 && s.ovRapid >= 0 && s.ovSpindle >= 0), "overrides are not negative");
  } else if (r.kind == machines::ReplyKind::kStatus) {
    fuzz::Fail("a status reply the strict parser refuses", st.ToString());
  } else {
    FUZZ_CHECK(!st.message().empty(), "a refused status says why");
  }
  return 0;
}
