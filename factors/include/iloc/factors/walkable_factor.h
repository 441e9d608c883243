#pragma once
/// Walkable-area factor (map matching): a pose inside a shop or outside the
/// floor's outline is pulled back to where people walk.
///
///   r = d(xy) / sigma                                      [dimensionless]
///
/// where d(xy) (m) is the distance from xy to the nearest walkable cell of
/// a WalkableGrid (0 in the corridors), bicubically interpolated between
/// the cells (ceres::BiCubicInterpolator, so it is differentiable), and
/// sigma (m) how far from the walkable area a pose may plausibly be (the
/// plan's accuracy and the walker's width). Clamped outside the grid: the
/// grid has a margin around the plan (20 m by default), beyond which the
/// residual stays at its value on the grid's edge and gives no pull.
/// Blocks, in order: xy[2] (m, map frame = the plan's frame).

#include <stdexcept>

#include <ceres/autodiff_cost_function.h>
#include <ceres/cubic_interpolation.h>

#include "iloc/factors/whitening.h"
#include "iloc/core/walkable_grid.h"

namespace iloc {

class WalkableFactor {
 public:
  static constexpr int kNumResiduals = 1;
  static constexpr int kXySize = 2;

  /// `grid` must outlive the factor. @throws std::invalid_argument unless
  /// sigma is finite and > 0.
  WalkableFactor(const WalkableGrid& grid, double sigma_m)
      : data_(grid.distances().data(), 0, grid.rows(), 0, grid.cols()),
        interpolator_(data_),
        origin_(grid.origin()),
        cell_m_(grid.cell_m()),
        inv_sigma_(internal::InverseSigma(sigma_m, "WalkableFactor")) {}

  // The interpolator points into data_: a copy would point into another's.
  WalkableFactor(const WalkableFactor&) = delete;
  WalkableFactor& operator=(const WalkableFactor&) = delete;

  template <typename T>
  bool operator()(const T* const xy, T* residual) const {
    // Cell (row, col) has its centre at origin + (col + 0.5, row + 0.5) * cell.
    const T col = (xy[0] - T(origin_.x())) / T(cell_m_) - T(0.5);
    const T row = (xy[1] - T(origin_.y())) / T(cell_m_) - T(0.5);
    T d;
    interpolator_.Evaluate(row, col, &d);
    residual[0] = d * T(inv_sigma_);
    return true;
  }

  static ceres::CostFunction* Create(const WalkableGrid& grid, double sigma_m) {
    return new ceres::AutoDiffCostFunction<WalkableFactor, kNumResiduals, kXySize>(
        new WalkableFactor(grid, sigma_m));
  }

 private:
  ceres::Grid2D<double, 1> data_;
  ceres::BiCubicInterpolator<ceres::Grid2D<double, 1>> interpolator_;
  Eigen::Vector2d origin_;
  double cell_m_, inv_sigma_;
};

}  // namespace iloc
