#pragma once
/// The regular files below a folder, as the readers look for their inputs.

#include <string>
#include <vector>

namespace iloc {

/// Every regular file below `dir` (recursively), sorted by path. Folders
/// reached through a symbolic link are followed (a floor's traces linked in
/// from elsewhere), each real folder once: a link back up the tree is not a
/// loop. Sub-folders without read permission are left out. Empty if `dir`
/// is no folder.
std::vector<std::string> RegularFilesUnder(const std::string& dir);

}  // namespace iloc
