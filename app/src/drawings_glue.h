// The drawings every job writes — `gbcam mill PART`, `gbcam mill JOB.toml` and the demo (issue 20):
// the glue between the values the runner returns (part, stocks, tool paths, deviation maps) and
// render/'s drawings. app/ converts a toolpath::Toolpath into render's polylines here (render/
// never sees the toolpath module).
#pragma once

#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "gbuf/raster.h"
#include "jobs/job.h"
#include "jobs/runner.h"
#include "progress.h"
#include "render/lines.h"
#include "render/view.h"
#include "toolpath/toolpath.h"

namespace app {

// The tool path as 3-D polylines: feed moves and arcs (chords within 0.01 mm) as cuts, straight
// downward feeds as plunges, rapids as rapids; drilling cycles expanded.
std::vector<render::PathPolyline> PathPolylines(const toolpath::Toolpath& tp);

// The part as a view object (mesh, CSG tree or volume).
render::ViewObject PartObject(const jobs::Part& part, int32_t id = 0);

// Drawings of a job run, into `dir`, registered in `files`:
//   drawing-part-iso.png/.svg  line drawing of the part (profile, crease, boundary and contour
//                              lines off its walls, toon fill)
//   drawing-contours.png       topographic map of the part (its depth on the verification grid)
//   drawing-deviation.png      the machined surface from the top in deviation colours, its
//                              contour lines and the whole program's tool path over it, with the legend
//   drawing-machined-iso.png   the machined stock from the iso view, deviation colours, contours,
//                              the tool path
//   sheet.png                  the part with the tool path beside the deviation drawing
//   NN-name-sheet.png          per operation: the part with that operation's path, and the
//                              machined surface after it (needs RunOptions::keepMaps)
gbuf::Status WriteJobDrawings(const jobs::JobSpec& job, const jobs::JobResult& r, const std::string& dir, Outputs& files,
                              Progress& progress);

}  // namespace app
