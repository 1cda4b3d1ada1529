// gbcam keys: the reference of every job-file and scene-file key (unit, default, range),
// generated from the readers' own tables (jobs::JobKeys, render::SceneKeys), so docs/keys.md
// cannot drift from what the readers accept.
#pragma once

#include <string>

namespace app {

// The reference as Markdown (docs/keys.md is this text).
std::string KeysMarkdown();

struct KeysArgs {
  std::string out;  // empty: stdout
};
int RunKeys(const KeysArgs& a);

}  // namespace app
