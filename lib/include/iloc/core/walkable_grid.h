#pragma once
/// Where a walker can be: a floor plan's polygons in metres (the outline
/// and the obstacles inside it) and the WalkableGrid rasterised from them,
/// which holds, per cell, the distance (m) to the nearest walkable cell: 0
/// in the corridors, growing into shops and outside the outline. The
/// particle map matcher weighs particles by it and the walkable factor
/// (factors/walkable_factor.h) penalises poses by it. Reading a plan from
/// a file is io/floor_plan.h.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace iloc {

/// A polygon ring in metres, the waypoints' frame (x east, y north).
using Ring = std::vector<Eigen::Vector2d>;
/// A polygon: its exterior ring then its holes (inside = even-odd).
using Polygon = std::vector<Ring>;

struct FloorPlan {
  double width_m = 0, height_m = 0;
  std::vector<Polygon> outline;    ///< walkable inside (the largest feature)
  std::vector<Polygon> obstacles;  ///< not walkable (every other feature)
  /// The floor the plan names (ILC: its features' "floor" property, when
  /// they all give the same); "" when it names none.
  std::string floor;
};

class WalkableGrid {
 public:
  /// Rasterises the plan plus a margin of `margin_m` around [0, width] x
  /// [0, height] at `cell_m` (a cell whose centre is inside the outline and
  /// outside every obstacle is walkable) and computes the exact Euclidean
  /// distance from every cell to the nearest walkable one. @throws
  /// std::invalid_argument if nothing is walkable or the grid would exceed
  /// 2e7 cells.
  explicit WalkableGrid(const FloorPlan& plan, double cell_m = 0.25, double margin_m = 20.0);

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  double cell_m() const { return cell_; }
  /// Cell (row, col) has its centre at origin + ((col + 0.5), (row + 0.5)) * cell.
  Eigen::Vector2d origin() const { return origin_; }
  /// Distance (m) to walkable at a cell, clamped to the grid.
  double CellDistance(int row, int col) const;
  /// Bilinear distance at a point (clamped to the grid).
  double DistanceAt(const Eigen::Vector2d& xy) const;
  bool Walkable(const Eigen::Vector2d& xy) const { return DistanceAt(xy) < 0.5 * cell_; }
  /// Share of the plan's [0, width] x [0, height] that is walkable.
  double walkable_fraction() const { return walkable_fraction_; }
  /// Row-major distances (the data for an interpolator).
  const std::vector<double>& distances() const { return d_; }

 private:
  int rows_ = 0, cols_ = 0;
  double cell_ = 0.25;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  double walkable_fraction_ = 0;
  std::vector<double> d_;
};

}  // namespace iloc
