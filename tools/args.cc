#include "args.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "iloc/io/atomic_file.h"

namespace iloc::tools {

Args::Args(std::string command, std::vector<FlagSpec> specs)
    : command_(std::move(command)), specs_(std::move(specs)) {}

const FlagSpec* Args::Find(const std::string& name) const {
  for (const FlagSpec& s : specs_) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

namespace {

// Levenshtein distance, with a swap of two neighbours counting one.
std::size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[a.size()][b.size()];
}

}  // namespace

std::string Args::DidYouMean(const std::string& name) const {
  // The flags it begins (an abbreviation) or that begin with it less a
  // unit; else the nearest within a third of its length (at least 2).
  std::vector<std::string> near;
  for (const FlagSpec& s : specs_) {
    if (s.name == name) continue;  // known, refused where it stands (an options file's "options")
    if (name.size() >= 3 && s.name.rfind(name, 0) == 0) near.push_back(s.name);
  }
  if (near.empty()) {
    const std::size_t limit = std::max<std::size_t>(2, name.size() / 3);
    std::size_t best = limit + 1;
    for (const FlagSpec& s : specs_) {
      if (s.name == name) continue;
      const std::size_t d = EditDistance(name, s.name);
      if (d > limit) continue;
      if (d < best) {
        best = d;
        near.clear();
      }
      if (d == best) near.push_back(s.name);
    }
  }
  if (near.empty() || near.size() > 3) return " (";
  std::string text = " (did you mean ";
  for (std::size_t i = 0; i < near.size(); ++i) {
    text += (i == 0 ? "--" : i + 1 == near.size() ? " or --" : ", --") + near[i];
  }
  return text + "? ";
}

void Args::Parse(int argc, char** argv, int first) {
  for (int i = first; i < argc; ++i) {
    std::string word = argv[i];
    if (word == "--help" || word == "-h") {
      help_ = true;
      continue;
    }
    if (word.rfind("--", 0) != 0 || word.size() == 2) {
      throw UsageError("unexpected argument '" + word + "' (flags start with --; see iloc " +
                       command_ + " --help)");
    }
    std::string name = word.substr(2);
    std::vector<std::string> vals;
    bool inline_value = false;
    const std::size_t eq = name.find('=');
    if (eq != std::string::npos) {
      vals.push_back(name.substr(eq + 1));
      name = name.substr(0, eq);
      inline_value = true;
    }
    const FlagSpec* spec = Find(name);
    if (spec == nullptr) {
      throw UsageError("unknown flag --" + name + " for 'iloc " + command_ + "'" +
                       DidYouMean(name) + "see iloc " + command_ + " --help)");
    }
    if (spec->value_name.empty()) {
      if (inline_value) {
        throw UsageError("--" + name + " takes no value");
      }
      vals.push_back("true");
    } else if (!inline_value) {
      while (i + 1 < argc && std::string(argv[i + 1]).rfind("--", 0) != 0) {
        vals.push_back(argv[++i]);
        if (!spec->multi) break;
      }
      if (vals.empty()) {
        throw UsageError("--" + name + " needs a value (" + spec->value_name + ")");
      }
    }
    auto existing = std::find_if(values_.begin(), values_.end(),
                                 [&](const auto& v) { return v.first == name; });
    if (existing != values_.end()) {
      if (!spec->multi) throw UsageError("--" + name + " given twice");
      existing->second.insert(existing->second.end(), vals.begin(), vals.end());
    } else {
      values_.emplace_back(name, std::move(vals));
    }
  }
  if (help_) return;
  const auto file = std::find_if(values_.begin(), values_.end(),
                                 [](const auto& v) { return v.first == "options"; });
  if (file != values_.end()) ReadOptionsFile(file->second.back());
  for (const FlagSpec& s : specs_) {
    if (s.required && !Has(s.name)) {
      throw UsageError("missing required flag --" + s.name + " " + s.value_name + " (see iloc " +
                       command_ + " --help)");
    }
  }
}

void Args::ReadOptionsFile(const std::string& path) {
  options_file_ = path;
  const std::string where = "--options " + path;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError(where + ": cannot be read (" + WhyCannotOpen(path) + ")");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw UsageError(where + ": not JSON (" + e.what() + ")");
  }
  // A build's summary.json (its "version" beside them) holds the flags it
  // was given as "options".
  if (j.is_object() && j.contains("version") && j.contains("options") && j["options"].is_object()) {
    j = j["options"];
  }
  if (!j.is_object()) {
    throw UsageError(where + ": expected an object of flags, {\"flag-name\": value, ...}");
  }
  // One value as a flag's word: a string as it is, a number as written.
  auto word = [&](const std::string& key, const nlohmann::json& v) {
    if (v.is_string()) return v.get<std::string>();
    if (v.is_number_integer() || v.is_number_unsigned()) return v.dump();
    if (v.is_number_float()) return v.dump();  // the shortest text that reads back the same
    throw UsageError(where + ": \"" + key + "\" takes a string or a number, not " + v.dump());
  };
  for (const auto& [key, value] : j.items()) {
    const FlagSpec* spec = Find(key);
    if (spec == nullptr || key == "options") {
      throw UsageError(where + ": unknown flag \"" + key + "\" for 'iloc " + command_ + "'" +
                       DidYouMean(key) + "see iloc " + command_ + " --help)");
    }
    // Every value is checked, also those the command line overrides.
    std::vector<std::string> vals;
    if (spec->value_name.empty()) {
      if (!value.is_boolean()) {
        throw UsageError(where + ": \"" + key + "\" is a flag without a value: true or false");
      }
      if (value.get<bool>()) vals.push_back("true");
    } else if (value.is_array()) {
      if (!spec->multi) throw UsageError(where + ": \"" + key + "\" takes one value, not a list");
      for (const nlohmann::json& v : value) vals.push_back(word(key, v));
      if (vals.empty()) throw UsageError(where + ": \"" + key + "\" needs a value");
    } else {
      vals.push_back(word(key, value));
    }
    // The command line wins (a list too: it replaces the file's).
    const bool given =
        std::any_of(values_.begin(), values_.end(), [&](const auto& v) { return v.first == key; });
    if (!given && !vals.empty()) {
      values_.emplace_back(key, std::move(vals));
      from_file_.insert(key);
    }
  }
}

std::string Args::FromOptionsFile(const std::string& message) const {
  // Errors about the file itself name it already.
  if (options_file_.empty() || message.find("--options " + options_file_) != std::string::npos) {
    return "";
  }
  auto flag_char = [](char ch) {
    return std::isalnum(static_cast<unsigned char>(ch)) || ch == '-' || ch == '_';
  };
  // `what` in the message as a whole word: not inside a longer flag name or
  // path (--floor-plan is not --floor-plan-cell-m).
  auto appears = [&](const std::string& what) {
    for (std::size_t at = message.find(what); at != std::string::npos;
         at = message.find(what, at + 1)) {
      const std::size_t after = at + what.size();
      const bool starts = at == 0 || !flag_char(message[at - 1]) || what.front() == '-';
      const bool ends =
          after == message.size() ||
          (!flag_char(message[after]) && message[after] != '/' &&
           !(message[after] == '.' && after + 1 < message.size() && flag_char(message[after + 1])));
      if (starts && ends) return true;
    }
    return false;
  };
  // First a flag named, then a path the file gave: a value of a PATH / FILE
  // / DIR flag, or one with '/' or '.' in it and a letter (not a number, nor
  // a word such as "off").
  std::string blamed, path;
  for (const auto& [name, vals] : values_) {
    if (from_file_.count(name) && appears("--" + name)) {
      blamed = name;
      break;
    }
  }
  for (const auto& [name, vals] : values_) {
    if (!from_file_.count(name)) continue;
    const FlagSpec* spec = Find(name);
    const bool takes_path =
        spec != nullptr &&
        (spec->value_name == "PATH" || spec->value_name == "FILE" || spec->value_name == "DIR");
    for (const std::string& v : vals) {
      const bool pathy =
          v.size() >= 2 && (takes_path || (v.find_first_of("/.") != std::string::npos &&
                                           std::any_of(v.begin(), v.end(), [](char ch) {
                                             return std::isalpha(static_cast<unsigned char>(ch));
                                           })));
      if (!pathy || !appears(v)) continue;
      if (blamed.empty()) blamed = name;
      if (blamed == name) path = v;
    }
  }
  if (blamed.empty()) return "";
  std::string said = " (--" + blamed + " came from --options " + options_file_;
  if (!path.empty() && std::filesystem::path(path).is_relative()) {
    std::error_code ec;
    const std::string cwd = std::filesystem::current_path(ec).string();
    said += "; a relative path there is read from the current folder";
    if (!ec) said += ", " + cwd;
  }
  return said + ")";
}

std::vector<Args::GivenFlag> Args::Given() const {
  std::vector<GivenFlag> given;
  for (const FlagSpec& s : specs_) {
    if (s.name == "options") continue;
    for (const auto& v : values_) {
      if (v.first == s.name) given.push_back({s.name, v.second, !s.value_name.empty(), s.multi});
    }
  }
  return given;
}

std::vector<std::pair<std::string, std::string>> Args::Defaults() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const FlagSpec& s : specs_) {
    const bool given = std::any_of(values_.begin(), values_.end(),
                                   [&](const auto& v) { return v.first == s.name; });
    if (!given && !s.default_value.empty()) out.emplace_back(s.name, s.default_value);
  }
  return out;
}

bool Args::Has(const std::string& name) const {
  asked_.insert(name);
  return std::any_of(values_.begin(), values_.end(),
                     [&](const auto& v) { return v.first == name; });
}

void Args::CheckOnly(const std::function<void()>& check) const {
  const std::set<std::string> asked = asked_;
  try {
    check();
  } catch (...) {
    asked_ = asked;
    throw;
  }
  asked_ = asked;
}

std::vector<std::string> Args::Unused() const {
  std::vector<std::string> unused;
  for (const auto& v : values_) {
    if (!asked_.count(v.first)) unused.push_back(v.first);
  }
  return unused;
}

std::vector<std::string> Args::GetAll(const std::string& name) const {
  asked_.insert(name);
  for (const auto& v : values_) {
    if (v.first == name) return v.second;
  }
  const FlagSpec* spec = Find(name);
  if (spec != nullptr && !spec->default_value.empty()) {
    return {spec->default_value};
  }
  return {};
}

std::string Args::Get(const std::string& name) const {
  const std::vector<std::string> all = GetAll(name);
  if (all.empty()) throw UsageError("missing flag --" + name);
  return all.back();
}

bool Args::Flag(const std::string& name) const { return Has(name); }

namespace {

// A finite decimal number, all of `s`; strtod also reads hexadecimal
// ("0x10" = 16), which is not what a user means.
bool ParseFinite(const std::string& s, double* v) {
  char* end = nullptr;
  errno = 0;
  *v = std::strtod(s.c_str(), &end);
  const bool hex = s.find_first_of("xX") != std::string::npos;
  return !s.empty() && *end == '\0' && errno == 0 && !hex && std::isfinite(*v);
}

}  // namespace

double Args::GetDouble(const std::string& name, double lo, double hi) const {
  const std::string s = Get(name);
  double v = 0;
  if (!ParseFinite(s, &v) || v < lo || v > hi) {
    std::ostringstream msg;
    msg << "--" << name << ": '" << s << "' is not a number in [" << lo << ", " << hi << "]";
    throw UsageError(msg.str());
  }
  return v;
}

double Args::GetFinite(const std::string& name) const {
  const std::string s = Get(name);
  double v = 0;
  if (!ParseFinite(s, &v)) throw UsageError("--" + name + ": '" + s + "' is not a number");
  return v;
}

long long Args::GetInt(const std::string& name, long long lo, long long hi) const {
  const std::string s = Get(name);
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno != 0 || v < lo || v > hi) {
    throw UsageError("--" + name + ": '" + s + "' is not an integer in [" + std::to_string(lo) +
                     ", " + std::to_string(hi) + "]");
  }
  return v;
}

std::string Args::GetChoice(const std::string& name,
                            const std::vector<std::string>& choices) const {
  const std::string v = Get(name);
  if (std::find(choices.begin(), choices.end(), v) != choices.end()) return v;
  std::string list;
  for (const std::string& c : choices) list += (list.empty() ? "" : "|") + c;
  throw UsageError("--" + name + ": '" + v + "' is not one of " + list);
}

std::string Args::Help() const {
  std::ostringstream out;
  out << "Flags:\n";
  for (const FlagSpec& s : specs_) {
    std::string left = "  --" + s.name;
    if (!s.value_name.empty()) {
      left += " " + s.value_name + (s.multi ? "..." : "");
    }
    out << left;
    // At least two spaces between the flag and its description.
    if (left.size() + 2 <= 26) {
      out << std::string(26 - left.size(), ' ');
    } else {
      out << "\n" << std::string(26, ' ');
    }
    out << s.help;
    if (s.required) out << " (required)";
    if (!s.default_value.empty()) out << " [default: " << s.default_value << "]";
    out << "\n";
  }
  out << "  --help                  this text\n";
  return out.str();
}

std::vector<FlagSpec> CommonFlags(bool always_json) {
  return {
      {"json", "",
       always_json ? "accepted for scripts: this command's report is always one JSON object"
                   : "print one JSON object on stdout instead of text"},
      {"quiet", "", "no progress or warnings on stderr"},
      {"progress", "MODE",
       "progress on stderr: tty (one line rewritten in place), log (whole lines with the elapsed "
       "time: each stage's start and end, and every --progress-every-s while it runs), off; "
       "auto is tty on a terminal, log otherwise (with --quiet: off, unless given as tty or log)",
       "auto"},
      {"progress-every-s", "S", "with log progress, a line at least this often while a stage runs",
       "10"},
      {"options", "FILE",
       "more flags from a JSON object {\"flag-name\": value}: a string or number, true for a "
       "flag without a value, a list for one with several; a flag on the command line wins "
       "(a list replaces the file's). A build's summary.json (its \"options\") reruns that "
       "build, its paths read as they were given"}};
}

}  // namespace iloc::tools
