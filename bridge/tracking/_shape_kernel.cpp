// The tracker's arithmetic (bridge/tracking/tracker.py, hands.py) compiled: the gated
// assignment of the carried labels, the running statistics of the distances between labels,
// the swap and unmatched searches over them, the per-label shape z-scores, the marker table,
// the motion update and the splitter's nearest-anchor table. Each function is the Python one
// step for step, on small (19 x 19) tables where numpy's per-call cost dominated (a two-hand
// frame 1.33 -> 0.61 ms with it, 0.96 -> 0.61 ms against the Python backend today).
//
// Units are the Python ones: millimetres, mm^2, 1/mm^2. Sums over a row follow numpy's order
// (its pairwise summation with 8 partial sums), so the results are numpy's to the last bit.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <utility>
#include <vector>

#include "../numpy_sum.hpp"

namespace py = pybind11;
using Table = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Indices = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

namespace {

// numpy's add.reduce of a row
double row_sum(const std::vector<double>& row) { return numpy_sum::sum(row.data(), row.size()); }

void check_square(const py::buffer_info& b, py::ssize_t k, const char* name) {
  if (b.ndim != 2 || b.shape[0] != k || b.shape[1] != k)
    throw std::invalid_argument(std::string(name) + " must be a square table of the labels");
}

// _ShapeStats.update: add one frame's markers (M, 3) mm (NaN rows unseen) to the running
// count, mean and variance (M, M) of the distances between labels, in place
void shape_update(py::array_t<double, py::array::c_style> count,
                  py::array_t<double, py::array::c_style> mean,
                  py::array_t<double, py::array::c_style> var, const Table& markers,
                  double horizon) {
  const auto m = markers.unchecked<2>();
  const py::ssize_t n = m.shape(0);
  if (m.shape(1) != 3) throw std::invalid_argument("markers must be (M, 3)");
  check_square(count.request(), n, "count");
  check_square(mean.request(), n, "mean");
  check_square(var.request(), n, "var");
  auto c = count.mutable_unchecked<2>();
  auto mu = mean.mutable_unchecked<2>();
  auto v = var.mutable_unchecked<2>();
  std::vector<char> seen(n);
  for (py::ssize_t i = 0; i < n; ++i) seen[i] = std::isfinite(m(i, 0));
  for (py::ssize_t i = 0; i < n; ++i) {
    if (!seen[i]) continue;
    for (py::ssize_t j = 0; j < n; ++j) {
      if (j == i || !seen[j]) continue;
      const double dx = m(i, 0) - m(j, 0), dy = m(i, 1) - m(j, 1), dz = m(i, 2) - m(j, 2);
      const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      c(i, j) += 1.0;
      const double alpha = 1.0 / std::min(std::max(c(i, j), 1.0), horizon);
      const double delta = d - mu(i, j);
      mu(i, j) += alpha * delta;
      v(i, j) = (1.0 - alpha) * (v(i, j) + alpha * delta * delta);
    }
  }
}

// The search steps on row-major tables: w, mu (K, K) the labels' shape weights (1/mm^2) and
// mean distances (mm), d (K, K) the distances between their points (mm), cost (K, N) each
// label's squared distance (mm^2) from its prediction to every point, cols (K,) the point of
// each label.

// HandTracker._swap_search: up to three greedy improving swaps of two labels' points
void swap_steps(const double* W, const double* MU, std::vector<std::int64_t>& cols,
                std::vector<double>& d, const double* C, py::ssize_t n, double gate2,
                double margin, double weight) {
  const py::ssize_t k = static_cast<py::ssize_t>(cols.size());
  std::vector<double> pc(k * k), err(k * k), row_err(k), row(k);
  for (int pass = 0; pass < 3; ++pass) {
    for (py::ssize_t a = 0; a < k; ++a)
      for (py::ssize_t b = 0; b < k; ++b) pc[a * k + b] = C[a * n + cols[b]];
    // candidates in np.nonzero's order (row-major over the upper triangle)
    std::vector<std::pair<py::ssize_t, py::ssize_t>> cand;
    for (py::ssize_t a = 0; a < k; ++a)
      for (py::ssize_t b = a + 1; b < k; ++b) {
        const double d_pred = pc[a * k + b] + pc[b * k + a] - pc[a * k + a] - pc[b * k + b];
        if (d_pred < margin && pc[a * k + b] <= gate2 && pc[b * k + a] <= gate2)
          cand.emplace_back(a, b);
      }
    if (cand.empty()) break;
    for (py::ssize_t a = 0; a < k; ++a) {
      for (py::ssize_t b = 0; b < k; ++b) {
        const double t = d[a * k + b] - MU[a * k + b];
        err[a * k + b] = W[a * k + b] * (t * t);
      }
      row.assign(err.begin() + a * k, err.begin() + (a + 1) * k);
      row_err[a] = row_sum(row);
    }
    // label i moved to j's point: sum_m w[i, m] (d[j, m] - mu[i, m])^2, less the i-j term
    auto moved = [&](py::ssize_t i, py::ssize_t j) {
      for (py::ssize_t m = 0; m < k; ++m) {
        const double t = d[j * k + m] - MU[i * k + m];
        row[m] = W[i * k + m] * (t * t);
      }
      return row_sum(row) - W[i * k + j] * (MU[i * k + j] * MU[i * k + j]);
    };
    std::size_t best = 0;
    double best_total = 0.0;
    for (std::size_t c = 0; c < cand.size(); ++c) {
      const auto [i, j] = cand[c];
      const double d_pred = pc[i * k + j] + pc[j * k + i] - pc[i * k + i] - pc[j * k + j];
      const double d_shape = moved(i, j) + moved(j, i) - (row_err[i] - err[i * k + j]) -
                             (row_err[j] - err[j * k + i]);
      const double total = d_pred + weight * d_shape;
      if (c == 0 || total < best_total) best = c, best_total = total;
    }
    if (!(best_total < 0.0)) break;
    const auto [i, j] = cand[best];
    std::swap(cols[i], cols[j]);
    for (py::ssize_t m = 0; m < k; ++m) std::swap(d[i * k + m], d[j * k + m]);
    for (py::ssize_t m = 0; m < k; ++m) std::swap(d[m * k + i], d[m * k + j]);
  }
}

// HandTracker._unmatched_search: up to two moves of a label to an unmatched point (pts (N, 3)
// mm) where the prediction and the weighted shape say it fits better
void unmatched_steps(const double* W, const double* MU, std::vector<std::int64_t>& cols,
                     std::vector<double>& d, const double* C, const double* X, py::ssize_t n,
                     double gate2, double margin, double weight) {
  const py::ssize_t k = static_cast<py::ssize_t>(cols.size());
  std::vector<double> row(k);
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<char> matched(n, 0);
    for (auto c : cols) matched[c] = 1;
    std::vector<py::ssize_t> free;
    for (py::ssize_t p = 0; p < n; ++p)
      if (!matched[p]) free.push_back(p);
    // candidates (label a, free point u) in np.nonzero's order (row-major)
    std::vector<std::pair<py::ssize_t, py::ssize_t>> cand;
    for (py::ssize_t a = 0; a < k; ++a)
      for (py::ssize_t u = 0; u < static_cast<py::ssize_t>(free.size()); ++u) {
        const double pc = C[a * n + free[u]];
        if (pc - C[a * n + cols[a]] < margin && pc <= gate2) cand.emplace_back(a, u);
      }
    if (cand.empty()) break;
    auto dist = [&](py::ssize_t p, py::ssize_t q) {  // scipy's euclidean
      double s = 0.0;
      for (int j = 0; j < 3; ++j) {
        const double t = X[3 * p + j] - X[3 * q + j];
        s += t * t;
      }
      return std::sqrt(s);
    };
    std::size_t best = 0;
    double best_total = 0.0;
    for (std::size_t c = 0; c < cand.size(); ++c) {
      const auto [a, u] = cand[c];
      for (py::ssize_t m = 0; m < k; ++m) {
        const double t = d[a * k + m] - MU[a * k + m];
        row[m] = W[a * k + m] * (t * t);
      }
      const double row_err = row_sum(row);
      for (py::ssize_t m = 0; m < k; ++m) {
        const double t = dist(free[u], cols[m]) - MU[a * k + m];
        row[m] = W[a * k + m] * (t * t);
      }
      const double moved = row_sum(row);
      const double d_pred = C[a * n + free[u]] - C[a * n + cols[a]];
      const double total = d_pred + weight * (moved - row_err);
      if (c == 0 || total < best_total) best = c, best_total = total;
    }
    if (!(best_total < 0.0)) break;
    const auto [a, u] = cand[best];
    std::vector<double> du(k);
    for (py::ssize_t m = 0; m < k; ++m) du[m] = dist(free[u], cols[m]);
    cols[a] = free[u];
    for (py::ssize_t m = 0; m < k; ++m) d[a * k + m] = d[m * k + a] = du[m];
    d[a * k + a] = 0.0;
  }
}

// _shape_z2 on row-major tables: label i's mean squared z-score of its distances
double z2_of(const double* W, const double* MU, const std::vector<double>& d, py::ssize_t k,
             py::ssize_t i, std::vector<double>& row) {
  std::int64_t weighted = 0;
  for (py::ssize_t j = 0; j < k; ++j) {
    const double t = d[i * k + j] - MU[i * k + j];
    row[j] = W[i * k + j] * (t * t);
    weighted += W[i * k + j] > 0.0;
  }
  return row_sum(row) / static_cast<double>(std::max<std::int64_t>(weighted, 1));
}

// _shape_z2: (K,) mean squared z-score of each label's distances d to the others
py::array_t<double> shape_z2(const Table& w, const Table& mu, const Table& d) {
  const py::ssize_t k = w.shape(0);
  check_square(w.request(), k, "w");
  check_square(mu.request(), k, "mu");
  check_square(d.request(), k, "d");
  const std::vector<double> dd(d.data(), d.data() + k * k);
  py::array_t<double> out(k);
  auto o = out.mutable_unchecked<1>();
  std::vector<double> row(k);
  for (py::ssize_t i = 0; i < k; ++i) o(i) = z2_of(w.data(), mu.data(), dd, k, i, row);
  return out;
}

// HandTracker._swap_search (the wrapper the tests compare with the Python): returns the new
// cols (K,) and d (K, K)
std::pair<Indices, Table> swap_search(const Table& w, const Table& mu, const Indices& cols_in,
                                      const Table& d_in, const Table& cost_rows, double gate2,
                                      double margin, double weight) {
  const py::ssize_t k = w.shape(0);
  check_square(w.request(), k, "w");
  check_square(mu.request(), k, "mu");
  check_square(d_in.request(), k, "d");
  if (cols_in.ndim() != 1 || cols_in.shape(0) != k || cost_rows.ndim() != 2 ||
      cost_rows.shape(0) != k)
    throw std::invalid_argument("cols (K,) and cost_rows (K, N) must match the labels");
  const py::ssize_t n_points = cost_rows.shape(1);
  std::vector<std::int64_t> cols(cols_in.data(), cols_in.data() + k);
  for (auto c : cols)
    if (c < 0 || c >= n_points) throw std::invalid_argument("cols outside cost_rows");
  std::vector<double> d(d_in.data(), d_in.data() + k * k);
  swap_steps(w.data(), mu.data(), cols, d, cost_rows.data(), n_points, gate2, margin, weight);
  Indices cols_out(k);
  std::copy(cols.begin(), cols.end(), cols_out.mutable_data());
  Table d_out({k, k});
  std::copy(d.begin(), d.end(), d_out.mutable_data());
  return {cols_out, d_out};
}

// HandTracker._carry's shape stage after the gated match (label rows r (K,) of rows, matched to
// points c (K,) of pts (N, 3) mm; cost (R, N) mm^2 of every carried row): the matched labels'
// tables from w_all, mu_all (M, M); when some weight is set, the swap search and (points left
// unmatched) the unmatched search (weight > 0), and the shape z-scores (suspect_z2 > 0): a
// label over suspect_z2 is released. Returns the sure labels' r and c, and released (N,): the
// label of each point the shape test released, -1 elsewhere.
py::tuple carry_shape(const Table& w_all, const Table& mu_all, const Indices& rows,
                      const Indices& r_in, const Indices& c_in, const Table& pts,
                      const Table& cost, double gate2, double margin, double weight,
                      double suspect_z2) {
  const py::ssize_t m = w_all.shape(0), k = r_in.shape(0), n = pts.shape(0);
  check_square(w_all.request(), m, "w_all");
  check_square(mu_all.request(), m, "mu_all");
  if (rows.ndim() != 1 || r_in.ndim() != 1 || c_in.ndim() != 1 || c_in.shape(0) != k ||
      pts.ndim() != 2 || pts.shape(1) != 3 || cost.ndim() != 2 ||
      cost.shape(0) != rows.shape(0) || cost.shape(1) != n)
    throw std::invalid_argument("rows (R,), r, c (K,), pts (N, 3), cost (R, N) expected");
  const auto R = rows.unchecked<1>();
  std::vector<std::int64_t> r(r_in.data(), r_in.data() + k), cols(c_in.data(), c_in.data() + k),
      labs(k);
  for (py::ssize_t a = 0; a < k; ++a) {
    if (r[a] < 0 || r[a] >= R.shape(0) || cols[a] < 0 || cols[a] >= n)
      throw std::invalid_argument("r or c out of range");
    labs[a] = R(r[a]);
    if (labs[a] < 0 || labs[a] >= m) throw std::invalid_argument("a row beyond the labels");
  }
  const double* WA = w_all.data();
  const double* MA = mu_all.data();
  const double* X = pts.data();
  std::vector<double> w(k * k), mu(k * k), d(k * k), c_r(k * n);
  bool weighted = false;
  for (py::ssize_t a = 0; a < k; ++a) {
    for (py::ssize_t b = 0; b < k; ++b) {
      w[a * k + b] = WA[labs[a] * m + labs[b]];
      mu[a * k + b] = MA[labs[a] * m + labs[b]];
      weighted = weighted || w[a * k + b] != 0.0;
      double s = 0.0;
      for (int j = 0; j < 3; ++j) {
        const double t = X[3 * cols[a] + j] - X[3 * cols[b] + j];
        s += t * t;
      }
      d[a * k + b] = std::sqrt(s);
    }
    std::copy(cost.data() + r[a] * n, cost.data() + (r[a] + 1) * n, c_r.begin() + a * n);
  }
  Indices released(n);
  std::fill(released.mutable_data(), released.mutable_data() + n, -1);
  std::vector<char> sure(k, 1);
  if (weighted) {
    if (weight > 0.0) {
      swap_steps(w.data(), mu.data(), cols, d, c_r.data(), n, gate2, margin, weight);
      if (k < n) unmatched_steps(w.data(), mu.data(), cols, d, c_r.data(), X, n, gate2, margin,
                                 weight);
    }
    if (suspect_z2 > 0.0) {
      std::vector<double> row(k);
      auto rel = released.mutable_unchecked<1>();
      for (py::ssize_t a = 0; a < k; ++a)
        if (!(z2_of(w.data(), mu.data(), d, k, a, row) <= suspect_z2)) {
          sure[a] = 0;
          rel(cols[a]) = labs[a];
        }
    }
  }
  std::vector<std::int64_t> r_out, c_out;
  for (py::ssize_t a = 0; a < k; ++a)
    if (sure[a]) r_out.push_back(r[a]), c_out.push_back(cols[a]);
  Indices r_arr(static_cast<py::ssize_t>(r_out.size())), c_arr(static_cast<py::ssize_t>(c_out.size()));
  std::copy(r_out.begin(), r_out.end(), r_arr.mutable_data());
  std::copy(c_out.begin(), c_out.end(), c_arr.mutable_data());
  return py::make_tuple(r_arr, c_arr, released);
}

// HandTracker._carry's assignment when the gated matching has one obvious answer. The
// tracked labels (finite rows of pos (M, 3) mm) are predicted at constant velocity vel (M, 3)
// mm/s, dt s ahead (dt <= 0: where they were), and cost (K, N) holds their squared distances
// (mm^2) to the points pts (N, 3). Each label may keep a point within the gate (cost <= gate2)
// or stay unmatched at cost gate2. When every label's cheapest choice is strict and no two
// labels choose the same point, taking it is the one optimal assignment, the one scipy's
// linear_sum_assignment returns: matched (label row, point) pairs r, c. Otherwise (a tie, or
// two labels after one point) unique is false, r and c empty, and the caller asks scipy.
struct GatedMatch {
  Indices rows;
  Table cost;
  Indices r, c;
  bool unique;
};

GatedMatch gated_match(const Table& pos, const Table& vel, double dt, const Table& pts,
                       double gate2) {
  if (pos.ndim() != 2 || pos.shape(1) != 3 || vel.ndim() != 2 || vel.shape(0) != pos.shape(0) ||
      vel.shape(1) != 3 || pts.ndim() != 2 || pts.shape(1) != 3)
    throw std::invalid_argument("pos, vel (M, 3) and pts (N, 3) expected");
  const auto P = pos.unchecked<2>();
  const auto V = vel.unchecked<2>();
  const auto X = pts.unchecked<2>();
  const py::ssize_t m = P.shape(0), n = X.shape(0);
  std::vector<std::int64_t> rows;
  for (py::ssize_t i = 0; i < m; ++i)
    if (std::isfinite(P(i, 0))) rows.push_back(i);
  const py::ssize_t k = static_cast<py::ssize_t>(rows.size());
  Table cost({k, n});
  auto C = cost.mutable_unchecked<2>();
  std::vector<std::int64_t> choice(k, -1);  // a point, -1 unmatched, -2 no obvious answer
  std::vector<char> taken(n, 0);
  bool unique = true;
  for (py::ssize_t a = 0; a < k; ++a) {
    double pred[3];
    for (int j = 0; j < 3; ++j)
      pred[j] = dt > 0.0 ? P(rows[a], j) + V(rows[a], j) * dt : P(rows[a], j);
    double best = INFINITY, second = INFINITY;
    std::int64_t at = -1;
    for (py::ssize_t b = 0; b < n; ++b) {
      double s = 0.0;  // scipy's sqeuclidean, term by term
      for (int j = 0; j < 3; ++j) {
        const double t = pred[j] - X(b, j);
        s += t * t;
      }
      C(a, b) = s;
      if (s < best) second = best, best = s, at = b;
      else if (s < second) second = s;
    }
    if (best < gate2 && second > best) choice[a] = at;
    else if (best > gate2) choice[a] = -1;
    else unique = false;
    if (unique && choice[a] >= 0) {
      if (taken[choice[a]]) unique = false;
      taken[choice[a]] = 1;
    }
  }
  Indices rows_out(k);
  std::copy(rows.begin(), rows.end(), rows_out.mutable_data());
  std::vector<std::int64_t> r, c;
  if (unique)
    for (py::ssize_t a = 0; a < k; ++a)
      if (choice[a] >= 0) r.push_back(a), c.push_back(choice[a]);
  Indices r_out(static_cast<py::ssize_t>(r.size())), c_out(static_cast<py::ssize_t>(c.size()));
  std::copy(r.begin(), r.end(), r_out.mutable_data());
  std::copy(c.begin(), c.end(), c_out.mutable_data());
  return {rows_out, cost, r_out, c_out, unique};
}

// HandTracker._markers: (M, 3) mm, the points pts (N, 3) in label order (labels (N,), -1
// unlabeled; a label given twice keeps the later point, as numpy's assignment does), NaN
// where a label has none
Table markers_of(const Indices& labels, const Table& pts, py::ssize_t m) {
  if (labels.ndim() != 1 || pts.ndim() != 2 || pts.shape(1) != 3 ||
      pts.shape(0) != labels.shape(0))
    throw std::invalid_argument("labels (N,) and pts (N, 3) expected");
  const auto L = labels.unchecked<1>();
  const auto X = pts.unchecked<2>();
  Table out({m, static_cast<py::ssize_t>(3)});
  double* o = out.mutable_data();
  std::fill(o, o + 3 * m, NAN);
  for (py::ssize_t i = 0; i < L.shape(0); ++i) {
    if (L(i) < 0) continue;
    if (L(i) >= m) throw std::invalid_argument("a label beyond the marker set");
    for (int j = 0; j < 3; ++j) o[3 * L(i) + j] = X(i, j);
  }
  return out;
}

// HandTracker._accept's motion update, given this frame's markers (M, 3) mm (NaN unseen) and
// the carried pos, vel (M, 3): the new velocity (mm/s), from the labels seen in both frames
// dt s apart (dt <= 0: those keep their velocity), 0 elsewhere; last_seen (M, 3) takes the
// markers seen, in place
Table accept_motion(const Table& markers, const Table& pos, const Table& vel,
                    py::array_t<double, py::array::c_style> last_seen, double dt) {
  const py::ssize_t m = markers.shape(0);
  for (const py::buffer_info& b : {markers.request(), pos.request(), vel.request(),
                                   last_seen.request()})
    if (b.ndim != 2 || b.shape[0] != m || b.shape[1] != 3)
      throw std::invalid_argument("markers, pos, vel and last_seen must be (M, 3)");
  const auto K = markers.unchecked<2>();
  const auto P = pos.unchecked<2>();
  const auto V = vel.unchecked<2>();
  auto S = last_seen.mutable_unchecked<2>();
  Table out({m, static_cast<py::ssize_t>(3)});
  auto O = out.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < m; ++i) {
    const bool seen = std::isfinite(K(i, 0)), both = seen && std::isfinite(P(i, 0));
    for (int j = 0; j < 3; ++j) {
      O(i, j) = !both ? 0.0 : dt > 0.0 ? (K(i, j) - P(i, j)) / dt : V(i, j);
      if (seen) S(i, j) = K(i, j);
    }
  }
  return out;
}

// hands._nearest: for each point (N, 3) mm, the anchor set (a list of (K_h, 3) mm tables; rows
// with a non-finite coordinate left out) holding its nearest anchor, -1 if none, and that
// distance (inf if none; a later set wins only when strictly nearer); for each set, its finite
// anchors' distances to the nearest point (inf without points)
py::tuple nearest_sets(const Table& points, const std::vector<Table>& anchors) {
  if (points.ndim() != 2 || points.shape(1) != 3)
    throw std::invalid_argument("points must be (N, 3)");
  const auto X = points.unchecked<2>();
  const py::ssize_t n = X.shape(0);
  Indices which(n);
  Table best(n);
  auto W = which.mutable_unchecked<1>();
  auto B = best.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) W(i) = -1, B(i) = INFINITY;
  py::list to_points;
  for (std::size_t h = 0; h < anchors.size(); ++h) {
    const Table& a = anchors[h];
    if (a.ndim() != 2 || a.shape(1) != 3) throw std::invalid_argument("anchors must be (K, 3)");
    const auto A = a.unchecked<2>();
    std::vector<py::ssize_t> rows;
    for (py::ssize_t r = 0; r < A.shape(0); ++r)
      if (std::isfinite(A(r, 0)) && std::isfinite(A(r, 1)) && std::isfinite(A(r, 2)))
        rows.push_back(r);
    Table to(static_cast<py::ssize_t>(rows.size()));
    auto T = to.mutable_unchecked<1>();
    for (std::size_t r = 0; r < rows.size(); ++r) T(r) = INFINITY;
    for (py::ssize_t i = 0; i < n && !rows.empty(); ++i) {
      double d_min = INFINITY;
      for (std::size_t r = 0; r < rows.size(); ++r) {
        double s = 0.0;
        for (int j = 0; j < 3; ++j) {
          const double t = X(i, j) - A(rows[r], j);
          s += t * t;
        }
        const double d = std::sqrt(s);
        d_min = std::min(d_min, d);
        T(r) = std::min(T(r), d);
      }
      if (d_min < B(i)) B(i) = d_min, W(i) = static_cast<std::int64_t>(h);
    }
    to_points.append(to);
  }
  return py::make_tuple(which, best, to_points);
}

}  // namespace

PYBIND11_MODULE(_shape_kernel, m) {
  m.doc() = "The tracker's arithmetic, compiled (bridge.tracking.tracker, bridge.tracking.hands).";
  m.def("shape_update", &shape_update, py::arg("count"), py::arg("mean"), py::arg("var"),
        py::arg("markers"), py::arg("horizon"));
  m.def("shape_z2", &shape_z2, py::arg("w"), py::arg("mu"), py::arg("d"));
  m.def("swap_search", &swap_search, py::arg("w"), py::arg("mu"), py::arg("cols"),
        py::arg("d"), py::arg("cost_rows"), py::arg("gate2"), py::arg("margin"),
        py::arg("weight"));
  py::class_<GatedMatch>(m, "GatedMatch")
      .def_readonly("rows", &GatedMatch::rows)
      .def_readonly("cost", &GatedMatch::cost)
      .def_readonly("r", &GatedMatch::r)
      .def_readonly("c", &GatedMatch::c)
      .def_readonly("unique", &GatedMatch::unique);
  m.def("gated_match", &gated_match, py::arg("pos"), py::arg("vel"), py::arg("dt"),
        py::arg("pts"), py::arg("gate2"));
  m.def("carry_shape", &carry_shape, py::arg("w_all"), py::arg("mu_all"), py::arg("rows"),
        py::arg("r"), py::arg("c"), py::arg("pts"), py::arg("cost"), py::arg("gate2"),
        py::arg("margin"), py::arg("weight"), py::arg("suspect_z2"));
  m.def("nearest_sets", &nearest_sets, py::arg("points"), py::arg("anchors"));
  m.def("markers_of", &markers_of, py::arg("labels"), py::arg("pts"), py::arg("m"));
  m.def("accept_motion", &accept_motion, py::arg("markers"), py::arg("pos"), py::arg("vel"),
        py::arg("last_seen"), py::arg("dt"));
}
