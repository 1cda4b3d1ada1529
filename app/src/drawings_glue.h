// The drawings a mill run, the demo and every job write (issue 20): the glue between the values
// the pipelines already have (part, G-buffer, stock height field, tool path, deviation) and
// render/'s drawings. app/ converts a toolpath::Toolpath into render's polylines here (render/
// never sees the toolpath module).
#pragma once

#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "gbuf/raster.h"
#include "pipeline.h"
#include "render/lines.h"
#include "render/view.h"
#include "toolpath/toolpath.h"

namespace app {

struct JobSpec;
struct JobOutcome;

// The tool path as 3-D polylines: feed moves and arcs (chords within 0.01 mm) as cuts, straight
// downward feeds as plunges, rapids as rapids; drilling cycles expanded.
std::vector<render::PathPolyline> PathPolylines(const toolpath::Toolpath& tp);

// The part as a view object (mesh, CSG tree or volume).
render::ViewObject PartObject(const Part& part, int32_t id = 0);

// Drawings of a mill run (also the demo's), into `dir`, registered in `outputs`:
//   drawing-part-iso.png/.svg  line drawing of the part (profile, crease, boundary and contour
//                              lines off its walls, toon fill)
//   drawing-part-top.png       the same from the top, with contour lines
//   drawing-contours.png       topographic map of the part (its tool-axis depth plane)
//   drawing-deviation.png      the machined surface from the top in deviation colours, its
//                              contour lines and the tool path over it, with the legend
//   drawing-machined-iso.png   the machined stock from the iso view, deviation colours, contours,
//                              the tool path
// `partDepth` is the part's tool-axis depth plane; `machined` and `deviation` share a grid.
gbuf::Status WriteMillDrawings(const Part& part, const gbuf::Raster<double>& partDepth,
                               const gbuf::Raster<double>& machined, const gbuf::Raster<double>& deviation,
                               double rangeMm, double floorZ, const toolpath::Toolpath& tp,
                               const std::string& dir, Outputs& outputs, Progress& progress);

// Drawings of a job, into `dir`: the part drawings and topographic map as above, and one setup
// sheet per operation (NN-name-sheet.png: the part from the iso view with that operation's tool
// path over it, and the machined surface after it in deviation colours with its contour lines and
// the path), reading each operation's stock back from the EXR the job wrote. `partV` is the part's
// depth on the verification grid.
gbuf::Status WriteJobDrawings(const JobSpec& job, JobOutcome& out, const gbuf::Raster<double>& partV,
                              const std::string& dir, Progress& progress);

}  // namespace app
