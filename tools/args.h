#pragma once
// Command-line flags of the iloc subcommands.
//
// gflags keeps one global namespace of flags per program and takes one value
// per flag; iloc's subcommands each have their own flags (listed by
// `iloc <command> --help`) and some take several values (`--input A B C`),
// so the tool parses its own. Forms: `--name value`, `--name=value`, and for
// booleans `--name`. A multi-valued flag takes every following word that
// does not start with "--".

#include <cstdio>
#include <functional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace iloc::tools {

/// A usage error: bad or missing flags. The tool prints it and exits 1.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct FlagSpec {
  std::string name;                ///< without the leading "--"
  std::string value_name;          ///< e.g. "DIR"; empty for a boolean flag
  std::string help;                ///< with units
  std::string default_value = "";  ///< shown in --help; "" = none
  bool required = false;
  bool multi = false;  ///< takes one or more values
};

class Args {
 public:
  Args(std::string command, std::vector<FlagSpec> specs);

  /// Parses argv[first..argc). @throws UsageError.
  void Parse(int argc, char** argv, int first);

  bool Has(const std::string& name) const;
  /// The value, or the default. @throws UsageError if neither.
  std::string Get(const std::string& name) const;
  std::vector<std::string> GetAll(const std::string& name) const;
  bool Flag(const std::string& name) const;
  /// Numeric values, checked to lie in [lo, hi]. @throws UsageError.
  double GetDouble(const std::string& name, double lo, double hi) const;
  long long GetInt(const std::string& name, long long lo, long long hi) const;
  /// A finite number; its bounds are the caller's (an options struct's
  /// IsValid: option_flags.h). @throws UsageError.
  double GetFinite(const std::string& name) const;
  /// The value, which must be one of `choices`. @throws UsageError.
  std::string GetChoice(const std::string& name, const std::vector<std::string>& choices) const;

  /// Runs `check`, which reads flags to check their values, without
  /// counting what it reads as used: a flag that does not apply in the mode
  /// run still gets Unused()'s warning, and a malformed value is still an
  /// error. @throws what `check` throws.
  void CheckOnly(const std::function<void()>& check) const;

  /// The flags section of `iloc <command> --help`.
  std::string Help() const;
  /// Flags given on the command line that the command never looked at (in
  /// the mode it ran, they do not apply).
  std::vector<std::string> Unused() const;
  bool help_requested() const { return help_; }
  /// The flags given (on the command line or by --options), in the order
  /// of the command's flags, without --options itself: replayed by
  /// --options, they rerun the command.
  struct GivenFlag {
    std::string name;
    std::vector<std::string> values;
    bool takes_value = true;  ///< false: a flag without a value (given = on)
    bool multi = false;
  };
  std::vector<GivenFlag> Given() const;
  /// The default of every flag not given that has one.
  std::vector<std::pair<std::string, std::string>> Defaults() const;
  /// The subcommand these flags are for ("build-map").
  const std::string& command() const { return command_; }
  /// For an error `message` that names a flag --options gave (as --NAME, or
  /// a path it gave, as a whole word): " (--NAME came from --options FILE)",
  /// with "; a relative path there is read from the current folder, DIR"
  /// when the path named is relative; else "" (also for errors about the
  /// file itself, which name it).
  std::string FromOptionsFile(const std::string& message) const;

 private:
  const FlagSpec* Find(const std::string& name) const;
  /// For an unknown flag: " (did you mean --x?" with the flags nearest to
  /// `name` (by edit distance, or those it begins), else " (", to be
  /// followed by "see iloc COMMAND --help)".
  std::string DidYouMean(const std::string& name) const;
  /// Adds the flags of a JSON object (--options) not given already.
  /// @throws UsageError naming the file and the key.
  void ReadOptionsFile(const std::string& path);
  std::string command_;
  std::vector<FlagSpec> specs_;
  std::vector<std::pair<std::string, std::vector<std::string>>> values_;
  mutable std::set<std::string> asked_;  // flags the command looked at
  std::string options_file_;             // --options, when given
  std::set<std::string> from_file_;      // the flags it gave
  bool help_ = false;
};

/// A subcommand of `iloc`.
struct Command {
  std::string name;
  std::string summary;  ///< one line for `iloc help`
  std::string usage;    ///< longer text for `iloc <name> --help`
  std::vector<FlagSpec> flags;
  /// Runs with parsed flags; returns the exit code.
  std::function<int(const Args&)> run;
  /// Its report is JSON with or without --json (build-map, refine, track).
  bool always_json = false;
};

/// A number as --help shows a default ("%.6g").
inline std::string DefaultText(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

/// Flags every command has; --json's help says whether it changes anything.
std::vector<FlagSpec> CommonFlags(bool always_json = false);

}  // namespace iloc::tools
