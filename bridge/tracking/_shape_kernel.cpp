// The tracker's learnt-shape arithmetic (bridge/tracking/tracker.py) compiled: the running
// statistics of the distances between labels, the swap search over them and the per-label
// shape z-scores. Each function is the Python one step for step, on small (19 x 19) tables
// where numpy's per-call cost dominated (a two-hand frame 1.33 -> 1.05 ms with it).
//
// Units are the Python ones: millimetres, mm^2, 1/mm^2. Sums over a row follow numpy's order
// (its pairwise summation with 8 partial sums), so the results are numpy's to the last bit.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <utility>
#include <vector>

namespace py = pybind11;
using Table = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Indices = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

namespace {

// numpy's pairwise sum of a[0..n) (DOUBLE_pairwise_sum, n <= 128 here)
double pairwise(const double* a, std::size_t n) {
  if (n < 8) {
    double res = 0.0;
    for (std::size_t i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    std::size_t i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  const std::size_t half = (n / 2) - (n / 2) % 8;
  return pairwise(a, half) + pairwise(a + half, n - half);
}

// numpy's add.reduce of a row
double row_sum(const std::vector<double>& row) { return pairwise(row.data(), row.size()); }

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

// _shape_z2: (K,) mean squared z-score of each label's distances d to the others
py::array_t<double> shape_z2(const Table& w, const Table& mu, const Table& d) {
  const py::ssize_t k = w.shape(0);
  check_square(w.request(), k, "w");
  check_square(mu.request(), k, "mu");
  check_square(d.request(), k, "d");
  const auto W = w.unchecked<2>();
  const auto M = mu.unchecked<2>();
  const auto D = d.unchecked<2>();
  py::array_t<double> out(k);
  auto o = out.mutable_unchecked<1>();
  std::vector<double> row(k);
  for (py::ssize_t i = 0; i < k; ++i) {
    std::int64_t weighted = 0;
    for (py::ssize_t j = 0; j < k; ++j) {
      const double t = D(i, j) - M(i, j);
      row[j] = W(i, j) * (t * t);
      weighted += W(i, j) > 0.0;
    }
    o(i) = row_sum(row) / static_cast<double>(std::max<std::int64_t>(weighted, 1));
  }
  return out;
}

// HandTracker._swap_search: up to three greedy improving swaps of two labels' points;
// returns the new cols (K,) and d (K, K)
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
  const auto W = w.unchecked<2>();
  const auto MU = mu.unchecked<2>();
  const auto C = cost_rows.unchecked<2>();
  const py::ssize_t n_points = cost_rows.shape(1);
  std::vector<std::int64_t> cols(cols_in.data(), cols_in.data() + k);
  for (auto c : cols)
    if (c < 0 || c >= n_points) throw std::invalid_argument("cols outside cost_rows");
  std::vector<double> d(d_in.data(), d_in.data() + k * k);
  std::vector<double> pc(k * k), err(k * k), row_err(k), row(k);
  for (int pass = 0; pass < 3; ++pass) {
    for (py::ssize_t a = 0; a < k; ++a)
      for (py::ssize_t b = 0; b < k; ++b) pc[a * k + b] = C(a, cols[b]);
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
        const double t = d[a * k + b] - MU(a, b);
        err[a * k + b] = W(a, b) * (t * t);
      }
      row.assign(err.begin() + a * k, err.begin() + (a + 1) * k);
      row_err[a] = row_sum(row);
    }
    // label i moved to j's point: sum_m w[i, m] (d[j, m] - mu[i, m])^2, less the i-j term
    auto moved = [&](py::ssize_t i, py::ssize_t j) {
      for (py::ssize_t m = 0; m < k; ++m) {
        const double t = d[j * k + m] - MU(i, m);
        row[m] = W(i, m) * (t * t);
      }
      return row_sum(row) - W(i, j) * (MU(i, j) * MU(i, j));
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
  Indices cols_out(k);
  std::copy(cols.begin(), cols.end(), cols_out.mutable_data());
  Table d_out({k, k});
  std::copy(d.begin(), d.end(), d_out.mutable_data());
  return {cols_out, d_out};
}

}  // namespace

PYBIND11_MODULE(_shape_kernel, m) {
  m.doc() = "The tracker's learnt-shape arithmetic, compiled (bridge.tracking.tracker).";
  m.def("shape_update", &shape_update, py::arg("count"), py::arg("mean"), py::arg("var"),
        py::arg("markers"), py::arg("horizon"));
  m.def("shape_z2", &shape_z2, py::arg("w"), py::arg("mu"), py::arg("d"));
  m.def("swap_search", &swap_search, py::arg("w"), py::arg("mu"), py::arg("cols"),
        py::arg("d"), py::arg("cost_rows"), py::arg("gate2"), py::arg("margin"),
        py::arg("weight"));
}
