#pragma once
// Flags bound to the fields of a library options struct, in the manner of
// colmap's option manager: a flag names the field it sets, the default that
// `--help` shows is the field's value in the struct the command starts from
// (MapBuilderOptions for build-map, RefineSolverDefaults() for refine), a
// flag given sets its field and nothing else, and the bounds are the
// struct's own IsValid, whose message is reported naming the flag. One home
// for every option: a default changed in the library is the command's too.
//
// Use:
//   OptionFlags<MapBuilderOptions> f;
//   f.Number("rssi-sigma-db", "DB", "RSSI noise (dB)", "rssi_sigma_db",
//            [](MapBuilderOptions& o) -> double& { return o.rssi_sigma_db; });
//   spec.flags = f.Specs(MapBuilderOptions{});      // --help
//   MapBuilderOptions o;  f.Apply(args, &o);        // the run

#include <cstddef>
#include <functional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "args.h"

namespace iloc::tools {

template <class Options>
class OptionFlags {
 public:
  template <class T>
  using Field = std::function<T&(Options&)>;

  /// A number; the field holds the flag's value times `times`, divided by
  /// `over` (degrees on the command line, radians in the struct: kPi, 180,
  /// computed as the library writes v * kPi / 180, bit for bit).
  OptionFlags& Number(const std::string& name, const std::string& value_name,
                      const std::string& help, const std::string& field_name, Field<double> field,
                      double times = 1.0, double over = 1.0) {
    Bind b{{name, value_name, help}, field_name, {}, {}};
    b.show = [field, times, over](const Options& o) {
      Options copy = o;
      return DefaultText(field(copy) * over / times);
    };
    b.set = [name, field, times, over](const Args& args, Options* o) {
      field(*o) = args.GetFinite(name) * times / over;
    };
    binds_.push_back(std::move(b));
    return *this;
  }

  /// A whole number (int, std::size_t, ...).
  template <class I>
  OptionFlags& Integer(const std::string& name, const std::string& value_name,
                       const std::string& help, const std::string& field_name, Field<I> field,
                       long long lo, long long hi) {
    Bind b{{name, value_name, help}, field_name, {}, {}};
    b.show = [field](const Options& o) {
      Options copy = o;
      return std::to_string(field(copy));
    };
    b.set = [name, field, lo, hi](const Args& args, Options* o) {
      field(*o) = static_cast<I>(args.GetInt(name, lo, hi));
    };
    binds_.push_back(std::move(b));
    return *this;
  }

  /// One of named values: `names` is the enum table (name, value), its
  /// names the only ones accepted.
  template <class T>
  OptionFlags& Choice(const std::string& name, const std::string& value_name,
                      const std::string& help, const std::string& field_name, Field<T> field,
                      std::vector<std::pair<std::string, T>> names) {
    Bind b{{name, value_name, help + ": " + Join(names)}, field_name, {}, {}};
    b.show = [field, names](const Options& o) {
      Options copy = o;
      for (const auto& [text, value] : names) {
        if (field(copy) == value) return text;
      }
      return std::string();
    };
    b.set = [name, field, names](const Args& args, Options* o) {
      std::vector<std::string> choices;
      for (const auto& n : names) choices.push_back(n.first);
      const std::string v = args.GetChoice(name, choices);
      for (const auto& [text, value] : names) {
        if (text == v) field(*o) = value;
      }
    };
    binds_.push_back(std::move(b));
    return *this;
  }

  /// on|off for a bool.
  OptionFlags& OnOff(const std::string& name, const std::string& help,
                     const std::string& field_name, Field<bool> field) {
    return Choice<bool>(name, "ON", help, field_name, field, {{"on", true}, {"off", false}});
  }

  /// Anything else: how the struct reads as the flag's text (its default)
  /// and how a given flag sets it; `field_names` (space-separated) are the
  /// fields it sets, for IsValid's messages.
  OptionFlags& Custom(FlagSpec spec, const std::string& field_name,
                      std::function<std::string(const Options&)> show,
                      std::function<void(const Args&, Options*)> set) {
    binds_.push_back({std::move(spec), field_name, std::move(show), std::move(set)});
    return *this;
  }

  /// The flags as the command lists them, each default `defaults`' value.
  std::vector<FlagSpec> Specs(const Options& defaults) const {
    std::vector<FlagSpec> specs;
    for (const Bind& b : binds_) {
      FlagSpec s = b.spec;
      s.default_value = b.show(defaults);
      specs.push_back(std::move(s));
    }
    return specs;
  }

  /// Sets the field of every flag given (in the table's order), then checks
  /// the struct: its IsValid message, as a usage error naming the flag of
  /// the field it names. @throws UsageError.
  /// `adjust` (may be empty) runs after the flags are set and before the
  /// check: what the command derives from them (a venue's corridor spacing
  /// from its size).
  void Apply(const Args& args, Options* o, const std::function<void(Options*)>& adjust = {}) const {
    for (const Bind& b : binds_) {
      if (args.Has(b.spec.name)) b.set(args, o);
    }
    if (adjust) adjust(o);
    std::string error;
    if (!o->IsValid(&error)) throw UsageError(NameTheFlag(args, error));
  }

  /// Whether any of the table's flags is given.
  bool AnyGiven(const Args& args) const {
    bool any = false;
    for (const Bind& b : binds_) any = args.Has(b.spec.name) || any;
    return any;
  }

  /// `error` (an IsValid message, "XOptions: field ...") with the flag of
  /// the field it names in front ("--flag VALUE: ..."); as it is when no
  /// flag sets that field.
  std::string NameTheFlag(const Args& args, const std::string& error) const {
    const std::size_t colon = error.find(": ");
    const std::string what = colon == std::string::npos ? error : error.substr(colon + 2);
    // The flags that set the field the message starts with; a given one
    // first (it is what the user can change).
    const Bind* named = nullptr;
    for (const Bind& b : binds_) {
      std::istringstream fields(b.field_name);
      for (std::string f; fields >> f;) {
        if (what.compare(0, f.size(), f) != 0) continue;
        if (what.size() > f.size() && what[f.size()] != ' ' && what[f.size()] != ',' &&
            what[f.size()] != ':')
          continue;
        if (named == nullptr || (args.Has(b.spec.name) && !args.Has(named->spec.name))) named = &b;
      }
    }
    if (named == nullptr) return error;
    const std::string value = args.Has(named->spec.name) && !named->spec.value_name.empty()
                                  ? " " + args.Get(named->spec.name)
                                  : "";
    return "--" + named->spec.name + value + ": " + what;
  }

 private:
  struct Bind {
    FlagSpec spec;
    std::string field_name;
    std::function<std::string(const Options&)> show;
    std::function<void(const Args&, Options*)> set;
  };
  template <class T>
  static std::string Join(const std::vector<std::pair<std::string, T>>& names) {
    std::string out;
    for (const auto& n : names) out += (out.empty() ? "" : "|") + n.first;
    return out;
  }
  std::vector<Bind> binds_;
};

}  // namespace iloc::tools
