// The built-in sample part of `gbcam demo`: a sculpted relief on a plate, made in code (no
// download), closed and consistently wound.
#pragma once

#include "gbuf/mesh.h"

namespace jobs {

// Height of the relief's top surface at (x, y), mm; the plate spans [0, 90] × [0, 60].
double DemoReliefHeight(double x, double y);

// Closed mesh of the relief: the top surface sampled every `cellMm`, four walls and a bottom.
gbuf::Mesh DemoPart(double cellMm = 0.5);

}  // namespace jobs
