#include "iloc/core/walkable_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace iloc {
namespace {

// Marks the cells (row-major, rows x cols, cell centres at origin + (c +
// 0.5, r + 0.5) * cell) inside the polygon (even-odd over its rings).
void Fill(const Polygon& poly, const Eigen::Vector2d& origin, double cell, int rows, int cols,
          std::vector<char>* mask) {
  double ymin = std::numeric_limits<double>::infinity(), ymax = -ymin;
  for (const Ring& r : poly) {
    for (const Eigen::Vector2d& p : r) {
      ymin = std::min(ymin, p.y());
      ymax = std::max(ymax, p.y());
    }
  }
  const int r0 = std::max(0, static_cast<int>(std::floor((ymin - origin.y()) / cell - 0.5)));
  const int r1 = std::min(rows - 1, static_cast<int>(std::ceil((ymax - origin.y()) / cell - 0.5)));
  std::vector<double> xs;
  for (int row = r0; row <= r1; ++row) {
    const double y = origin.y() + (row + 0.5) * cell;
    xs.clear();
    for (const Ring& r : poly) {
      for (std::size_t i = 0; i < r.size(); ++i) {
        const Eigen::Vector2d& a = r[i];
        const Eigen::Vector2d& b = r[(i + 1) % r.size()];
        if ((a.y() > y) != (b.y() > y))
          xs.push_back(a.x() + (y - a.y()) * (b.x() - a.x()) / (b.y() - a.y()));
      }
    }
    std::sort(xs.begin(), xs.end());
    for (std::size_t i = 0; i + 1 < xs.size(); i += 2) {
      const int c0 = std::max(0, static_cast<int>(std::ceil((xs[i] - origin.x()) / cell - 0.5)));
      const int c1 =
          std::min(cols - 1, static_cast<int>(std::floor((xs[i + 1] - origin.x()) / cell - 0.5)));
      for (int col = c0; col <= c1; ++col) (*mask)[static_cast<std::size_t>(row) * cols + col] = 1;
    }
  }
}

// Felzenszwalb-Huttenlocher 1-D squared distance transform of f (n values,
// stride `stride` from `f0`), in place.
void Edt1d(double* f0, int n, int stride, std::vector<double>* buf, std::vector<int>* v,
           std::vector<double>* z) {
  const double inf = std::numeric_limits<double>::infinity();
  buf->resize(n);
  for (int i = 0; i < n; ++i) (*buf)[i] = f0[static_cast<std::ptrdiff_t>(i) * stride];
  const std::vector<double>& f = *buf;
  v->assign(n, 0);
  z->assign(n + 1, 0);
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] == inf) continue;
    if (k < 0) {
      k = 0;
      (*v)[0] = q;
      (*z)[0] = -inf;
      (*z)[1] = inf;
      continue;
    }
    double s;
    while (true) {
      const int p = (*v)[k];
      s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * (q - p));
      if (s <= (*z)[k] && k > 0) {
        --k;
        continue;
      }
      break;
    }
    if (s <= (*z)[k]) {  // k == 0: replace
      (*v)[0] = q;
      (*z)[0] = -inf;
      (*z)[1] = inf;
      continue;
    }
    ++k;
    (*v)[k] = q;
    (*z)[k] = s;
    (*z)[k + 1] = inf;
  }
  if (k < 0) return;  // no finite value on this line
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while ((*z)[j + 1] < q) ++j;
    const int p = (*v)[j];
    f0[static_cast<std::ptrdiff_t>(q) * stride] = double(q - p) * (q - p) + f[p];
  }
}

}  // namespace

WalkableGrid::WalkableGrid(const FloorPlan& plan, double cell_m, double margin_m) : cell_(cell_m) {
  if (!(cell_m > 0) || !(margin_m >= 0) || !(plan.width_m > 0) || !(plan.height_m > 0)) {
    throw std::invalid_argument("walkable grid: cell, plan size must be > 0 and the margin >= 0");
  }
  origin_ = Eigen::Vector2d(-margin_m, -margin_m);
  const double cols = std::ceil((plan.width_m + 2 * margin_m) / cell_m);
  const double rows = std::ceil((plan.height_m + 2 * margin_m) / cell_m);
  if (cols * rows > 2e7) {
    throw std::invalid_argument("walkable grid: more than 2e7 cells; use a coarser cell");
  }
  cols_ = static_cast<int>(cols);
  rows_ = static_cast<int>(rows);
  const std::size_t n = static_cast<std::size_t>(rows_) * cols_;
  std::vector<char> in_outline(n, 0), in_obstacle(n, 0);
  for (const Polygon& p : plan.outline) Fill(p, origin_, cell_, rows_, cols_, &in_outline);
  for (const Polygon& p : plan.obstacles) Fill(p, origin_, cell_, rows_, cols_, &in_obstacle);
  const double inf = std::numeric_limits<double>::infinity();
  d_.assign(n, inf);
  std::size_t walkable = 0, inside_plan = 0;
  for (int r = 0; r < rows_; ++r) {
    for (int c = 0; c < cols_; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * cols_ + c;
      const bool w = in_outline[i] && !in_obstacle[i];
      if (w) d_[i] = 0;
      const Eigen::Vector2d xy = origin_ + Eigen::Vector2d(c + 0.5, r + 0.5) * cell_;
      if (xy.x() >= 0 && xy.y() >= 0 && xy.x() <= plan.width_m && xy.y() <= plan.height_m) {
        ++inside_plan;
        walkable += w;
      }
    }
  }
  if (walkable == 0) throw std::invalid_argument("walkable grid: no cell of the plan is walkable");
  walkable_fraction_ = inside_plan > 0 ? static_cast<double>(walkable) / inside_plan : 0.0;
  std::vector<double> buf, z;
  std::vector<int> v;
  for (int c = 0; c < cols_; ++c) Edt1d(d_.data() + c, rows_, cols_, &buf, &v, &z);
  for (int r = 0; r < rows_; ++r) {
    Edt1d(d_.data() + static_cast<std::size_t>(r) * cols_, cols_, 1, &buf, &v, &z);
  }
  for (double& x : d_) x = std::sqrt(x) * cell_;
}

double WalkableGrid::CellDistance(int row, int col) const {
  row = std::clamp(row, 0, rows_ - 1);
  col = std::clamp(col, 0, cols_ - 1);
  return d_[static_cast<std::size_t>(row) * cols_ + col];
}

double WalkableGrid::DistanceAt(const Eigen::Vector2d& xy) const {
  // Clamped before the cast (a far or non-finite point must not overflow).
  const double fc = std::clamp((xy.x() - origin_.x()) / cell_ - 0.5, -1.0, double(cols_));
  const double fr = std::clamp((xy.y() - origin_.y()) / cell_ - 0.5, -1.0, double(rows_));
  if (!std::isfinite(fc) || !std::isfinite(fr)) return std::numeric_limits<double>::infinity();
  const int c = static_cast<int>(std::floor(fc)), r = static_cast<int>(std::floor(fr));
  const double a = fc - c, b = fr - r;
  return (1 - a) * (1 - b) * CellDistance(r, c) + a * (1 - b) * CellDistance(r, c + 1) +
         (1 - a) * b * CellDistance(r + 1, c) + a * b * CellDistance(r + 1, c + 1);
}

}  // namespace iloc
