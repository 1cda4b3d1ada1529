// Helical arcs from the chains of straight feeds that sample them (a roughing's helix entry is
// made as points on a circle whose Z falls with the angle): each chain of at least three feeds
// whose points lie on one circle in XY, turn one way, and move Z in proportion to the angle
// becomes G2/G3 helices of at most 180° each, where the arc strays from the chords it replaces
// by no more than `maxSagittaMm` (the arc bulges outward of them: the job's arc tolerance).
// Other moves are kept as they are (level arcs are arc fitting's, cam/arc_fit.h).
//
// Tolerances: a point is on the circle within 1e-6 mm, and its Z on the helix within 1e-6 mm —
// the chains this is for are computed from cos/sin of exact angles (errors ~1e-15 mm); anything
// further off is not a sampled helix and stays straight.
#pragma once

#include "toolpath/toolpath.h"

namespace jobs {

// `tp` with its sampled helices as arcs (lines and operations of the moves kept; an arc takes
// the line and operation of the first feed it replaces). `replaced` (optional): feeds replaced.
toolpath::Toolpath FitHelices(const toolpath::Toolpath& tp, double maxSagittaMm, int64_t* replaced = nullptr);

}  // namespace jobs
