// The iloc command: `iloc <command> [flags]`. Exit codes: 0 ok, 1 bad input
// or flags, 2 solution not usable.

#include <glog/logging.h>

#include <cstdio>
#include <exception>
#include <iostream>
#include <new>

#include <unistd.h>
#include <string>

#include "args.h"
#include "commands.h"
#include "iloc/core/errors.h"
#include "iloc/core/version.h"

namespace {

using iloc::tools::Command;

std::vector<Command> AllCommands() {
  return {iloc::tools::MakeImportCommand(),      iloc::tools::MakeValidateCommand(),
          iloc::tools::MakeInfoCommand(),        iloc::tools::MakeSimulateCommand(),
          iloc::tools::MakeStepsCommand(),       iloc::tools::MakePdrCommand(),
          iloc::tools::MakeFitPathLossCommand(), iloc::tools::MakeLocateCommand(),
          iloc::tools::MakeTrackCommand(),       iloc::tools::MakeBuildMapCommand(),
          iloc::tools::MakeRefineCommand(),      iloc::tools::MakeReportCommand(),
          iloc::tools::MakePlanCommand()};
}

void PrintHelp(const std::vector<Command>& commands, std::ostream& out) {
  out << "iloc " << iloc::Version() << " - indoor localisation and mapping from phone sensors\n\n"
      << "Usage: iloc <command> [flags]    (iloc <command> --help for its flags)\n\nCommands:\n";
  char line[256];
  for (const Command& c : commands) {
    std::snprintf(line, sizeof(line), "  %-12s %s\n", c.name.c_str(), c.summary.c_str());
    out << line;
  }
  std::snprintf(line, sizeof(line), "  %-12s %s\n  %-12s %s\n", "help", "this text", "version",
                "print the version");
  out << line << "\nExit codes: 0 ok, 1 bad input or flags, 2 solution not usable.\n";
}

// An error message made safe for a terminal: control bytes and invalid
// UTF-8 (a binary file quoted in a parse error) become \xNN.
std::string Printable(const std::string& text) {
  std::string out;
  const auto* b = reinterpret_cast<const unsigned char*>(text.data());
  const std::size_t n = text.size();
  char hex[8];
  for (std::size_t i = 0; i < n;) {
    const unsigned char c = b[i];
    std::size_t len = c < 0x80           ? 1
                      : (c >> 5) == 0x6  ? 2
                      : (c >> 4) == 0xe  ? 3
                      : (c >> 3) == 0x1e ? 4
                                         : 0;
    bool ok = len > 0 && i + len <= n;
    for (std::size_t k = 1; ok && k < len; ++k) ok = (b[i + k] >> 6) == 0x2;
    if (ok && len == 1 && (c < 0x20 || c == 0x7f) && c != '\n') ok = false;
    if (ok && len == 2 && c == 0xc2 && b[i + 1] < 0xa0) ok = false;   // C1 controls
    if (ok && len == 2 && c < 0xc2) ok = false;                       // overlong
    if (ok && len == 3 && c == 0xed && b[i + 1] >= 0xa0) ok = false;  // surrogates
    if (!ok) {
      std::snprintf(hex, sizeof(hex), "\\x%02x", c);
      out += hex;
      ++i;
      continue;
    }
    out.append(text, i, len);
    i += len;
  }
  return out;
}

// Prints "iloc CMD: what" on stderr, first clearing a progress line.
void PrintError(const std::string& command, const std::string& what) {
  if (::isatty(STDERR_FILENO) == 1) std::cerr << "\r\033[K";
  std::cerr << "iloc " << command << ": " << Printable(what) << "\n";
}

// With --json (or a command that always prints JSON), an error is also one
// JSON object on stdout, so that a script reading stdout gets JSON either
// way: {"command": ..., "error": ..., "exit": 1}, and "out" when the
// command line gave --out (iloc report --plan-root matches a task's log to
// its plan line by it).
void PrintJsonError(const std::string& command, const std::string& what, int argc, char** argv) {
  nlohmann::json j = {{"command", command}, {"error", what}, {"exit", 1}};
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) j["out"] = std::string(argv[i + 1]);
    if (a.rfind("--out=", 0) == 0) j["out"] = a.substr(6);
  }
  iloc::tools::PrintJson(j);
  std::cout.flush();
}

// Whether --json was asked for, read from argv itself: a usage error can
// come before the flags are parsed.
bool JsonAsked(int argc, char** argv) {
  for (int i = 2; i < argc; ++i) {
    if (std::string(argv[i]) == "--json") return true;
  }
  return false;
}

void PrintCommandHelp(const Command& c) {
  std::vector<iloc::tools::FlagSpec> flags = c.flags;
  for (const auto& f : iloc::tools::CommonFlags(c.always_json)) flags.push_back(f);
  iloc::tools::Args args(c.name, flags);
  std::cout << "iloc " << c.name << ": " << c.summary << "\n\n" << c.usage << "\n\n" << args.Help();
}

}  // namespace

int main(int argc, char** argv) {
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = google::GLOG_WARNING;
  google::InitGoogleLogging(argv[0]);
  const std::vector<Command> commands = AllCommands();
  if (argc < 2) {  // a usage error: the help goes to stderr
    std::cerr << "iloc: no command given\n\n";
    PrintHelp(commands, std::cerr);
    return 1;
  }
  if (std::string(argv[1]) == "help" || std::string(argv[1]) == "--help" ||
      std::string(argv[1]) == "-h") {
    if (argc >= 3) {  // iloc help <command>
      const std::string what = argv[2];
      if (what == "help" || what == "version") {
        PrintHelp(commands, std::cout);
        return 0;
      }
      for (const Command& c : commands) {
        if (c.name == argv[2]) {
          PrintCommandHelp(c);
          return 0;
        }
      }
      std::cerr << "iloc: unknown command '" << Printable(argv[2]) << "' (see iloc help)\n";
      return 1;
    }
    PrintHelp(commands, std::cout);
    return 0;
  }
  const std::string name = argv[1];
  if (name == "version" || name == "--version") {
    if (argc == 3 && (std::string(argv[2]) == "--help" || std::string(argv[2]) == "-h")) {
      std::cout << "iloc version: prints the version\n";
      return 0;
    }
    if (argc > 2) {
      std::cerr << "iloc version: takes no arguments ('" << Printable(argv[2]) << "' given)\n";
      return 1;
    }
    std::cout << "iloc " << iloc::Version() << "\n";
    return 0;
  }
  for (const Command& c : commands) {
    if (c.name != name) continue;
    std::vector<iloc::tools::FlagSpec> flags = c.flags;
    for (const auto& f : iloc::tools::CommonFlags(c.always_json)) flags.push_back(f);
    iloc::tools::Args args(c.name, flags);
    const bool json = c.always_json || JsonAsked(argc, argv);
    auto fail = [&](const std::string& raw) {
      const std::string what = raw + args.FromOptionsFile(raw);
      PrintError(c.name, what);
      if (json) PrintJsonError(c.name, what, argc, argv);
      return 1;
    };
    try {
      args.Parse(argc, argv, 2);
      if (args.help_requested()) {
        PrintCommandHelp(c);
        return 0;
      }
      if (args.Flag("quiet")) FLAGS_minloglevel = google::GLOG_ERROR;
      (void)args.Flag("json");    // meaningful everywhere (some commands always print JSON)
      (void)args.Has("options");  // read by Parse
      // Checked for every command; those without progress have none to show.
      (void)args.GetChoice("progress", {"auto", "tty", "log", "off"});
      (void)args.GetDouble("progress-every-s", 0, 1e6);
      const int code = c.run(args);
      // A flag the run never read does not apply to what it did: say so
      // rather than let the user think it took effect.
      // Also under --quiet (a nightly job's flags are worth a line in its
      // log): a flag that does not apply is the command line's mistake, not
      // the data's.
      for (const std::string& f : args.Unused()) {
        PrintError(c.name, "warning: --" + f + " does not apply here and was ignored");
      }
      return code;
    } catch (const iloc::tools::UsageError& e) {
      return fail(e.what());
    } catch (const iloc::ParseError& e) {
      return fail(e.what());
    } catch (const std::invalid_argument& e) {
      return fail(e.what());
    } catch (const std::bad_alloc&) {
      return fail(
          "out of memory: the input or the flags (e.g. a long --duration-s) ask "
          "for more than this machine has");
    } catch (const std::exception& e) {
      return fail(std::string("error: ") + e.what());
    }
  }
  std::cerr << "iloc: unknown command '" << Printable(name) << "' (see iloc help)\n";
  return 1;
}
