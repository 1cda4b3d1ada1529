#include "iso_segments.h"

#include <algorithm>

namespace render::detail {

uint64_t IsoSegments::Key(int edge, int i, int j, int64_t level) const {
  // Edges 0 (bottom) and 2 (top) are horizontal edges of rows j and j + 1; 1 (right) and 3
  // (left) vertical edges of columns i + 1 and i.
  int ei = i, ej = j, vertical = 0;
  switch (edge) {
    case 0: break;
    case 1: ei = i + 1, vertical = 1; break;
    case 2: ej = j + 1; break;
    default: vertical = 1; break;
  }
  const uint64_t e = (static_cast<uint64_t>(ej) * static_cast<uint64_t>(nx_ + 1) + static_cast<uint64_t>(ei)) * 2 +
                     static_cast<uint64_t>(vertical);
  // Exact: the edge in the high 30 bits (grids up to 2^28 pixels), the level offset by 2^33 in the
  // low 34 (Cell drops levels beyond ±2^33).
  return e << 34 | static_cast<uint64_t>(level + (int64_t{1} << 33));
}

void IsoSegments::Cell(int i, int j, const double c[4], double value, int64_t level) {
  if (level <= -(int64_t{1} << 33) || level >= (int64_t{1} << 33)) return;
  // A corner within kOnLevel of the level (in the field's units: levels are integers) counts as on
  // it, i.e. above: a flat face at a level, whose samples scatter by rounding around it, then
  // lies wholly above instead of speckling, and its rim carries the line.
  constexpr double kOnLevel = 1e-7;
  const double v = value - kOnLevel;
  const int mask = (c[0] >= v) | (c[1] >= v) << 1 | (c[2] >= v) << 2 | (c[3] >= v) << 3;
  if (mask == 0 || mask == 15) return;
  // Corner positions; edge k joins corners k and k + 1 (mod 4): 0 bottom, 1 right, 2 top, 3 left.
  const float px[4] = {i + 0.5f, i + 1.5f, i + 1.5f, i + 0.5f};
  const float py[4] = {j + 0.5f, j + 0.5f, j + 1.5f, j + 1.5f};
  auto cross = [&](int e) {
    const int a = e, b = (e + 1) & 3;
    const double t = std::clamp((v - c[a]) / (c[b] - c[a]), 0.0, 1.0);
    return Eigen::Vector2f(static_cast<float>(px[a] + t * (px[b] - px[a])), static_cast<float>(py[a] + t * (py[b] - py[a])));
  };
  auto seg = [&](int e0, int e1) {
    segs_.push_back({Key(e0, i, j, level), Key(e1, i, j, level), cross(e0), cross(e1), level});
  };
  // Edges whose ends differ.
  int es[4], n = 0;
  for (int e = 0; e < 4; ++e)
    if (((mask >> e) & 1) != ((mask >> ((e + 1) & 3)) & 1)) es[n++] = e;
  if (n == 2) {
    seg(es[0], es[1]);
    return;
  }
  // Saddle (0101 or 1010): cut off each corner of the kind the centre is not.
  const bool centreAbove = 0.25 * (c[0] + c[1] + c[2] + c[3]) >= v;
  for (int k = 0; k < 4; ++k) {
    const bool above = (mask >> k) & 1;
    if (above != centreAbove) seg((k + 3) & 3, k);  // the two edges at corner k
  }
}

std::vector<Chain> IsoSegments::Chains() {
  std::vector<Chain> out;
  const size_t n = segs_.size();
  if (n == 0) return out;
  // Open addressing: key -> up to two segment ends (segment·2 + end).
  size_t cap = 16;
  int bits = 4;
  while (cap < 4 * n) cap <<= 1, ++bits;
  // Key 0 never occurs (it would be edge 0 at level −2^33, which Cell drops): it marks a free slot.
  struct Slot {
    uint64_t key = 0;
    int32_t e0 = -1, e1 = -1;
  };
  gbuf::LargeVector<Slot> table(cap);
  auto slotOf = [&](uint64_t key) -> Slot& {
    // Fibonacci hashing: the top bits of the product mix every bit of the key.
    size_t h = static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
    while (table[h].key != 0 && table[h].key != key) h = (h + 1) & (cap - 1);
    return table[h];
  };
  for (size_t s = 0; s < n; ++s)
    for (int end = 0; end < 2; ++end) {
      Slot& sl = slotOf(end ? segs_[s].kb : segs_[s].ka);
      sl.key = end ? segs_[s].kb : segs_[s].ka;
      const int32_t v = static_cast<int32_t>(2 * s + end);
      if (sl.e0 < 0) sl.e0 = v;
      else if (sl.e1 < 0) sl.e1 = v;
    }
  gbuf::LargeVector<uint8_t> used(n, 0);
  // The other segment end sharing the crossing of segment end `v` (−1: none).
  auto partner = [&](int32_t v) {
    const Seg& s = segs_[static_cast<size_t>(v / 2)];
    const Slot& sl = slotOf(v % 2 ? s.kb : s.ka);
    return sl.e0 == v ? sl.e1 : sl.e0;
  };
  auto point = [&](int32_t v) { return v % 2 ? segs_[static_cast<size_t>(v / 2)].b : segs_[static_cast<size_t>(v / 2)].a; };
  for (size_t s0 = 0; s0 < n; ++s0) {
    if (used[s0]) continue;
    used[s0] = 1;
    // Walk forward from end b, then backward from end a.
    std::vector<Eigen::Vector2f> fwd{segs_[s0].a, segs_[s0].b}, bwd;
    bool closed = false;
    int32_t v = static_cast<int32_t>(2 * s0 + 1);
    while (true) {
      const int32_t w = partner(v);
      if (w < 0) break;
      const size_t sw = static_cast<size_t>(w / 2);
      if (sw == s0) {
        closed = true;
        break;
      }
      if (used[sw]) break;
      used[sw] = 1;
      v = w ^ 1;  // leave by the segment's other end
      fwd.push_back(point(v));
    }
    if (!closed) {
      v = static_cast<int32_t>(2 * s0);
      while (true) {
        const int32_t w = partner(v);
        if (w < 0) break;
        const size_t sw = static_cast<size_t>(w / 2);
        if (used[sw]) break;
        used[sw] = 1;
        v = w ^ 1;
        bwd.push_back(point(v));
      }
    }
    Chain ch;
    ch.level = segs_[s0].level;
    ch.closed = closed;
    ch.pts.assign(bwd.rbegin(), bwd.rend());
    ch.pts.insert(ch.pts.end(), fwd.begin(), fwd.end());
    if (closed && ch.pts.size() > 1) ch.pts.pop_back();  // the first point is not repeated
    out.push_back(std::move(ch));
  }
  return out;
}

}  // namespace render::detail
