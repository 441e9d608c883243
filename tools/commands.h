#pragma once
// The iloc subcommands, one file each, and helpers they share.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "args.h"

namespace iloc::tools {

Command MakeImportCommand();
Command MakeValidateCommand();
Command MakeSimulateCommand();
Command MakeInfoCommand();

/// Session files named by `paths`: files as given, directories searched
/// (recursively) for *.session.jsonl, sorted. @throws UsageError if none.
std::vector<std::string> CollectSessionFiles(
    const std::vector<std::string>& paths);

/// Creates `dir` (and parents). @throws UsageError if it is not possible.
void EnsureDirectory(const std::string& dir);

/// Progress on stderr: only when stderr is a terminal and not --quiet.
class Progress {
 public:
  Progress(const Args& args, std::string what, std::size_t total);
  void Step(const std::string& item);
  void Done();

 private:
  bool enabled_;
  std::string what_;
  std::size_t total_, done_ = 0;
};

/// Prints `j` on stdout (pretty, one object).
void PrintJson(const nlohmann::json& j);

}  // namespace iloc::tools
