// The iloc command: `iloc <command> [flags]`. Exit codes: 0 ok, 1 bad input
// or flags, 2 solution not usable.

#include <glog/logging.h>

#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include "args.h"
#include "commands.h"
#include "iloc/core/errors.h"
#include "iloc/core/version.h"

namespace {

using iloc::tools::Command;

std::vector<Command> AllCommands() {
  return {iloc::tools::MakeImportCommand(), iloc::tools::MakeValidateCommand(),
          iloc::tools::MakeInfoCommand(),   iloc::tools::MakeSimulateCommand(),
          iloc::tools::MakeStepsCommand(),  iloc::tools::MakePdrCommand(),
          iloc::tools::MakeFitPathLossCommand(), iloc::tools::MakeLocateCommand(),
          iloc::tools::MakeTrackCommand(), iloc::tools::MakeBuildMapCommand(),
          iloc::tools::MakeRefineCommand(), iloc::tools::MakeReportCommand(),
          iloc::tools::MakePlanCommand()};
}

void PrintHelp(const std::vector<Command>& commands) {
  std::cout << "iloc " << iloc::Version()
            << " - indoor localisation and mapping from phone sensors\n\n"
            << "Usage: iloc <command> [flags]    (iloc <command> --help for "
               "its flags)\n\nCommands:\n";
  for (const Command& c : commands) {
    std::printf("  %-12s %s\n", c.name.c_str(), c.summary.c_str());
  }
  std::printf("  %-12s %s\n  %-12s %s\n", "help", "this text", "version",
              "print the version");
  std::cout << "\nExit codes: 0 ok, 1 bad input or flags, 2 solution not "
               "usable.\n";
}

}  // namespace

int main(int argc, char** argv) {
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = google::GLOG_WARNING;
  google::InitGoogleLogging(argv[0]);
  const std::vector<Command> commands = AllCommands();
  if (argc < 2 || std::string(argv[1]) == "help" ||
      std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    if (argc >= 3) {  // iloc help <command>
      for (const Command& c : commands) {
        if (c.name == argv[2]) {
          iloc::tools::Args args(c.name, c.flags);
          std::cout << "iloc " << c.name << ": " << c.summary << "\n\n"
                    << c.usage << "\n\n" << args.Help();
          return 0;
        }
      }
    }
    PrintHelp(commands);
    return argc < 2 ? 1 : 0;
  }
  const std::string name = argv[1];
  if (name == "version" || name == "--version") {
    std::cout << "iloc " << iloc::Version() << "\n";
    return 0;
  }
  for (const Command& c : commands) {
    if (c.name != name) continue;
    std::vector<iloc::tools::FlagSpec> flags = c.flags;
    for (const auto& f : iloc::tools::CommonFlags()) flags.push_back(f);
    iloc::tools::Args args(c.name, flags);
    try {
      args.Parse(argc, argv, 2);
      if (args.help_requested()) {
        std::cout << "iloc " << c.name << ": " << c.summary << "\n\n"
                  << c.usage << "\n\n" << args.Help();
        return 0;
      }
      if (args.Flag("quiet")) FLAGS_minloglevel = google::GLOG_ERROR;
      return c.run(args);
    } catch (const iloc::tools::UsageError& e) {
      std::cerr << "iloc " << c.name << ": " << e.what() << "\n";
      return 1;
    } catch (const iloc::ParseError& e) {
      std::cerr << "iloc " << c.name << ": " << e.what() << "\n";
      return 1;
    } catch (const std::invalid_argument& e) {
      std::cerr << "iloc " << c.name << ": " << e.what() << "\n";
      return 1;
    } catch (const std::exception& e) {
      std::cerr << "iloc " << c.name << ": error: " << e.what() << "\n";
      return 1;
    }
  }
  std::cerr << "iloc: unknown command '" << name << "' (see iloc help)\n";
  return 1;
}
