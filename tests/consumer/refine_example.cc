// `iloc refine` as another C++ program runs it: a session refined against a
// map through RefineSession, written as the command writes its --out
// (WriteTrajectoryCsv), and compared with the command's file.
//
//   refine_example MAP SESSION CLI_CSV OUT_CSV
//
// Prints "refine_example: ok" when the two trajectories agree row by row
// (the same times; positions within the CSV's rounding).

#include <cmath>
#include <cstdio>
#include <exception>
#include <string>

#include <iloc/io/csv.h>
#include <iloc/io/map_io.h>
#include <iloc/io/session_io.h>
#include <iloc/solvers/build_outputs.h>
#include <iloc/solvers/refine.h>

namespace {

int Run(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: refine_example MAP SESSION CLI_CSV OUT_CSV\n");
    return 2;
  }
  const iloc::LandmarkMap map = iloc::ReadLandmarkMap(argv[1]);
  const iloc::MapBuildResult r = iloc::RefineSession(iloc::ReadSession(argv[2]), map);
  if (!r.summary.IsSolutionUsable() || r.tracks.size() != 1) {
    std::fprintf(stderr, "refine_example: not usable: %s\n", r.summary.message.c_str());
    return 1;
  }
  iloc::WriteTrajectoryCsv(argv[4], r.tracks.front());
  const iloc::CsvTable cli = iloc::ReadCsvTable(argv[3]);
  const iloc::CsvTable lib = iloc::ReadCsvTable(argv[4]);
  if (cli.header != lib.header || cli.rows.size() != lib.rows.size() || cli.rows.empty()) {
    std::fprintf(stderr, "refine_example: %zu rows against the command's %zu\n", lib.rows.size(),
                 cli.rows.size());
    return 1;
  }
  double gap = 0;
  for (std::size_t i = 0; i < cli.rows.size(); ++i) {
    if (cli.rows[i][0] != lib.rows[i][0]) {
      std::fprintf(stderr, "refine_example: row %zu at t %s, the command's at %s\n", i,
                   lib.rows[i][0].c_str(), cli.rows[i][0].c_str());
      return 1;
    }
    for (const char* column : {"x_m", "y_m"}) {
      const int c = cli.Column(column);
      gap = std::fmax(gap, std::fabs(cli.Number(i, c) - lib.Number(i, c)));
    }
  }
  // The CSV writes millimetres: a gap of one unit there is rounding.
  if (gap > 0.0015) {
    std::fprintf(stderr, "refine_example: %.4f m from the command's trajectory\n", gap);
    return 1;
  }
  std::printf("refine_example: ok (%zu rows, largest gap %.4f m)\n", cli.rows.size(), gap);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "refine_example: %s\n", e.what());
    return 1;
  }
}
