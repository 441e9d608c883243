#pragma once
/// The regular files below a folder, as the readers look for their inputs.

#include <string>
#include <vector>

namespace iloc {

/// Every regular file below `dir` (recursively), sorted by path. A link to
/// a folder outside `dir` is followed (a floor's traces linked in from
/// elsewhere), each such folder once however many links lead to it; a link
/// to a folder inside `dir` is not (that folder is walked by its own path),
/// so a link back up the tree is no loop and every file has one name.
/// Empty if `dir` is no folder. @throws ParseError naming `dir` when a
/// folder below it cannot be read (permission, removed while walked).
std::vector<std::string> RegularFilesUnder(const std::string& dir);

}  // namespace iloc
