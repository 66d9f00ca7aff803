// The labeler's per-view arithmetic (bridge/labeling/image.py, projection.py, matching.py,
// triad.py)
// compiled: the PalmP frames, the PCA and view frames' centring, covariances and skewness
// signs (their eigenvectors stay numpy's), the triad's side errors, the distances to the
// predicted triad, the hand's radius, the depth images with their normalization, the squared
// distances from a view's points to the markers its network predicts, and their matching
// where it has one obvious answer. Each function is the
// numpy one step for step, on a few views of a few dozen points, where numpy's per-call cost
// was most of a CNN call's time outside the inference (a tracked hand's PalmP relabel
// 0.77 -> 0.45 ms on the development VM).
//
// Units are the Python ones: millimetres in the tracker's right-handed frame (mirrored for a
// left hand), the image's normalized frame (x, y in [0, 1], depth value in [0.1, 1.0]).
// Sums follow numpy's order (its sums over an axis of a few dozen points run sequentially,
// its sums of 3 start from 0), so the results are numpy's to the last bit, but for two
// things no caller reads: the sign of a zero where +0 and -0 tie for an extent (numpy's min
// and max keep either), and the payload of a NaN. Build without FMA contraction (setup.py).
// float64 inputs (float32 network output); the Python callers send other dtypes to numpy.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <utility>
#include <vector>

#include "../numpy_sum.hpp"

namespace py = pybind11;
using Doubles = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Floats = py::array_t<float, py::array::c_style | py::array::forcecast>;
using Indices = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

namespace {

constexpr py::ssize_t kSize = 52;     // image.SIZE
constexpr double kMargin = 0.1;       // image.MARGIN
constexpr double kNear = 1.0;         // image.DEPTH_NEAR
constexpr double kFar = 0.1;          // image.DEPTH_FAR
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kForbidden = 1e12;   // matching._FORBIDDEN

struct Vec {
  double x, y, z;
};

Vec sub(Vec a, Vec b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }

// projection.cross
Vec cross(Vec a, Vec b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// numpy's sum of 3 (add.reduce over a last axis of 3: from 0, in order)
double sum3(double a, double b, double c) { return ((0.0 + a) + b) + c; }

// projection._unit: v / norm(v)
Vec unit(Vec v) {
  const double n = std::sqrt(sum3(v.x * v.x, v.y * v.y, v.z * v.z));
  return {v.x / n, v.y / n, v.z / n};
}

// projection.frame_from_axes: rows (u', v, d') with d' = unit(d), u' = unit(u - (u.d') d'),
// v = d' x u'
void frame_from_axes(Vec u, Vec d, Vec rows[3]) {
  const Vec dn = unit(d);
  const double along = sum3(u.x * dn.x, u.y * dn.y, u.z * dn.z);
  const Vec un = unit({u.x - along * dn.x, u.y - along * dn.y, u.z - along * dn.z});
  rows[0] = un, rows[1] = cross(dn, un), rows[2] = dn;
}

bool finite(const double* p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

void check_points(const py::buffer_info& b, const char* name) {
  if (b.ndim != 3 || b.shape[2] != 3)
    throw std::invalid_argument(std::string(name) + " must have shape (B, P, 3)");
}

// numpy's reductions refuse empty inputs (its min / max have no identity): so do these
void check_nonempty(const py::buffer_info& b, const char* name) {
  if (b.shape[0] == 0 || b.shape[1] == 0)
    throw std::invalid_argument(std::string(name) + ": no views or no points");
}

void check_frames(const py::buffer_info& b, py::ssize_t views, const char* name) {
  if (b.ndim != 3 || b.shape[0] != views || b.shape[1] != 3 || b.shape[2] != 3)
    throw std::invalid_argument(std::string(name) + " must have shape (B, 3, 3), one a view");
}

// (views B, points P) of points (B, P, 3), B, P >= 1, checked against their frames (B, 3, 3)
std::pair<py::ssize_t, py::ssize_t> views_of(const Doubles& points, const Doubles& frames,
                                             const char* frames_name) {
  const auto pb = points.request();
  check_points(pb, "points");
  check_nonempty(pb, "points");
  check_frames(frames.request(), pb.shape[0], frames_name);
  return {pb.shape[0], pb.shape[1]};
}

// projection.palm_frames (without flip): frames (B, 3, 3), rows (u, v, d), from the points
// (B, P, 3) mm (NaN rows absent, the triad included) and the triad's points (B, 3, 3) mm
Doubles palm_frames(const Doubles& points, const Doubles& triads) {
  const auto [views, n] = views_of(points, triads, "triads");
  const double* p = points.data();
  const double* t = triads.data();
  Doubles out({views, py::ssize_t{3}, py::ssize_t{3}});
  double* f = out.mutable_data();
  for (py::ssize_t b = 0; b < views; ++b) {
    const double* tb = t + b * 9;
    const Vec t0{tb[0], tb[1], tb[2]}, t1{tb[3], tb[4], tb[5]}, t2{tb[6], tb[7], tb[8]};
    const Vec normal = cross(sub(t1, t0), sub(t2, t0));
    // the points' sum over the finite rows (numpy: a sum over axis 1, row after row)
    double sx = 0.0, sy = 0.0, sz = 0.0;
    py::ssize_t seen = 0;
    for (py::ssize_t i = 0; i < n; ++i) {
      const double* q = p + (b * n + i) * 3;
      if (!finite(q)) {
        sx += 0.0, sy += 0.0, sz += 0.0;  // numpy adds the zero it put there
        continue;
      }
      sx += q[0], sy += q[1], sz += q[2];
      ++seen;
    }
    const Vec tsum{(t0.x + t1.x) + t2.x, (t0.y + t1.y) + t2.y, (t0.z + t1.z) + t2.z};
    const Vec centre{tsum.x / 3.0, tsum.y / 3.0, tsum.z / 3.0};
    const double count = static_cast<double>(std::max<py::ssize_t>(seen - 3, 1));
    Vec toward{(sx - tsum.x) / count - centre.x, (sy - tsum.y) / count - centre.y,
               (sz - tsum.z) / count - centre.z};
    if (seen <= 3) toward = sub(t0, centre);
    Vec rows[3];
    frame_from_axes(toward, normal, rows);
    double* fb = f + b * 9;
    for (int r = 0; r < 3; ++r)
      fb[3 * r] = rows[r].x, fb[3 * r + 1] = rows[r].y, fb[3 * r + 2] = rows[r].z;
  }
  return out;
}

// projection._centred and _covariances: the points (B, P, 3) mm less their centroid (0 in
// the non-finite rows), with unit directions (B, 3) projected into the plane normal to each,
// and the sums (B, 3, 3) mm^2 of their outer products, point after point
py::tuple centred_covariances(const Doubles& points, const std::optional<Doubles>& directions) {
  const auto pb = points.request();
  check_points(pb, "points");
  check_nonempty(pb, "points");
  const py::ssize_t views = pb.shape[0], n = pb.shape[1];
  const double* dir = nullptr;
  if (directions) {
    if (directions->ndim() != 2 || directions->shape(0) != views || directions->shape(1) != 3)
      throw std::invalid_argument("directions must have shape (B, 3), one a view");
    dir = directions->data();
  }
  const double* p = points.data();
  Doubles centred({views, n, py::ssize_t{3}});
  Doubles cov({views, py::ssize_t{3}, py::ssize_t{3}});
  double* c = centred.mutable_data();
  double* k = cov.mutable_data();
  for (py::ssize_t b = 0; b < views; ++b) {
    const double* pv = p + b * n * 3;
    double* cv = c + b * n * 3;
    double sum[3] = {0.0, 0.0, 0.0};
    py::ssize_t seen = 0;
    for (py::ssize_t i = 0; i < n; ++i) {
      const bool ok = finite(pv + 3 * i);
      for (int j = 0; j < 3; ++j) sum[j] += ok ? pv[3 * i + j] : 0.0;
      seen += ok;
    }
    const double count = static_cast<double>(seen);
    for (py::ssize_t i = 0; i < n; ++i) {
      double* ci = cv + 3 * i;
      if (!finite(pv + 3 * i)) {
        ci[0] = ci[1] = ci[2] = 0.0;
        continue;
      }
      for (int j = 0; j < 3; ++j) ci[j] = pv[3 * i + j] - sum[j] / count;
    }
    if (dir) {
      const double* d = dir + 3 * b;
      for (py::ssize_t i = 0; i < n; ++i) {
        double* ci = cv + 3 * i;
        const double along = (ci[0] * d[0] + ci[1] * d[1]) + ci[2] * d[2];
        for (int j = 0; j < 3; ++j) ci[j] = ci[j] - along * d[j];
      }
    }
    double* kb = k + 9 * b;
    std::fill(kb, kb + 9, 0.0);
    for (py::ssize_t i = 0; i < n; ++i)
      for (int r = 0; r < 3; ++r)
        for (int q = 0; q < 3; ++q) kb[3 * r + q] += cv[3 * i + r] * cv[3 * i + q];
  }
  return py::make_tuple(centred, cov);
}

// projection._skew_signs of one view: +1 where the centred points c (n, 3) have a
// non-negative third moment along axis, else -1 (numpy's pairwise sum of the cubes)
double skew_sign(const double* c, py::ssize_t n, Vec axis, std::vector<double>& cubes) {
  cubes.resize(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    const double t = (c[3 * i] * axis.x + c[3 * i + 1] * axis.y) + c[3 * i + 2] * axis.z;
    cubes[i] = (t * t) * t;
  }
  return numpy_sum::sum(cubes.data(), cubes.size()) >= 0.0 ? 1.0 : -1.0;
}

// The frames (B, 3, 3) of projection.pca_frames (directions None: rows u, v, u x v of the
// eigenvectors vecs (B, 3, 3) of the largest and middle eigenvalues, each signed by its
// skewness) or projection.view_frames (unit directions d (B, 3): u the signed principal
// in-plane axis, frame_from_axes(u, d)), from centred_covariances' centred points
Doubles oriented_frames(const Doubles& centred, const Doubles& vecs,
                        const std::optional<Doubles>& directions) {
  const auto cb = centred.request();
  check_points(cb, "centred");
  const py::ssize_t views = cb.shape[0], n = cb.shape[1];
  check_frames(vecs.request(), views, "vecs");
  if (directions && (directions->ndim() != 2 || directions->shape(0) != views ||
                     directions->shape(1) != 3))
    throw std::invalid_argument("directions must have shape (B, 3), one a view");
  const double* c = centred.data();
  const double* e = vecs.data();
  Doubles out({views, py::ssize_t{3}, py::ssize_t{3}});
  double* f = out.mutable_data();
  std::vector<double> cubes;
  for (py::ssize_t b = 0; b < views; ++b) {
    const double* cv = c + b * n * 3;
    const double* eb = e + 9 * b;  // eigenvectors in columns, eigenvalues ascending
    const Vec largest{eb[2], eb[5], eb[8]};
    const double su = skew_sign(cv, n, largest, cubes);
    const Vec u{largest.x * su, largest.y * su, largest.z * su};
    Vec rows[3];
    if (!directions) {
      const Vec middle{eb[1], eb[4], eb[7]};
      const double sv = skew_sign(cv, n, middle, cubes);
      const Vec v{middle.x * sv, middle.y * sv, middle.z * sv};
      rows[0] = u, rows[1] = v, rows[2] = cross(u, v);
    } else {
      const double* dv = directions->data() + 3 * b;
      frame_from_axes(u, {dv[0], dv[1], dv[2]}, rows);
    }
    double* fb = f + 9 * b;
    for (int r = 0; r < 3; ++r)
      fb[3 * r] = rows[r].x, fb[3 * r + 1] = rows[r].y, fb[3 * r + 2] = rows[r].z;
  }
  return out;
}

// triad.triangle_errors: (T,) the worst side error (mm) of each triangle (T, 3, 3) mm (sides
// p0-p1, p1-p2, p0-p2) against the template (3,) mm at the least-squares scale clipped to
// [lo, hi] (numpy's clip and max: a NaN stays NaN)
Doubles triangle_errors(const Doubles& triangles, const Doubles& tmpl, double lo, double hi) {
  const auto tb = triangles.request();
  if (tb.ndim != 3 || tb.shape[1] != 3 || tb.shape[2] != 3)
    throw std::invalid_argument("triangles must have shape (T, 3, 3)");
  if (tmpl.ndim() != 1 || tmpl.shape(0) != 3)
    throw std::invalid_argument("the template must have shape (3,)");
  const py::ssize_t n = tb.shape[0];
  const double* p = triangles.data();
  const double t[3] = {tmpl.data()[0], tmpl.data()[1], tmpl.data()[2]};
  const double tt = (t[0] * t[0] + t[1] * t[1]) + t[2] * t[2];
  Doubles out(n);
  double* err = out.mutable_data();
  constexpr int kFrom[3] = {0, 1, 0}, kTo[3] = {1, 2, 2};
  for (py::ssize_t k = 0; k < n; ++k) {
    const double* q = p + 9 * k;
    double e[3];
    for (int s = 0; s < 3; ++s) {
      const double* a = q + 3 * kFrom[s];
      const double* b = q + 3 * kTo[s];
      const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
      e[s] = std::sqrt((dx * dx + dy * dy) + dz * dz);
    }
    double scale = ((e[0] * t[0] + e[1] * t[1]) + e[2] * t[2]) / tt;
    if (!std::isnan(scale)) scale = std::min(std::max(scale, lo), hi);
    double worst = -std::numeric_limits<double>::infinity();
    for (int s = 0; s < 3; ++s) {
      const double x = std::fabs(e[s] - scale * t[s]);
      if (std::isnan(x) || std::isnan(worst)) worst = kNaN;
      else worst = std::max(worst, x);
    }
    err[k] = worst;
  }
  return out;
}

// matching.distances_mm: (T, N) mm from targets (T, 3) mm to points (N, 3) mm
Doubles distances_mm(const Doubles& targets, const Doubles& points) {
  if (targets.ndim() != 2 || targets.shape(1) != 3 || points.ndim() != 2 ||
      points.shape(1) != 3)
    throw std::invalid_argument("targets (T, 3) and points (N, 3) expected");
  const py::ssize_t nt = targets.shape(0), np_ = points.shape(0);
  const double* a = targets.data();
  const double* b = points.data();
  Doubles out({nt, np_});
  double* d = out.mutable_data();
  for (py::ssize_t i = 0; i < nt; ++i)
    for (py::ssize_t j = 0; j < np_; ++j) {
      const double dx = b[3 * j] - a[3 * i], dy = b[3 * j + 1] - a[3 * i + 1],
                   dz = b[3 * j + 2] - a[3 * i + 2];
      d[i * np_ + j] = std::sqrt((dx * dx + dy * dy) + dz * dz);
    }
  return out;
}

// matching.hand_radius_mm of finite points (N, 3) mm, N >= 1: the upper median of their
// squared distances to the coordinate-wise upper median, its root, at least 1 mm
double hand_radius_mm(const Doubles& points) {
  if (points.ndim() != 2 || points.shape(1) != 3 || points.shape(0) == 0)
    throw std::invalid_argument("points must have shape (N, 3), N >= 1");
  const py::ssize_t n = points.shape(0), half = n / 2;
  const double* p = points.data();
  double median[3];
  std::vector<double> column(n);
  for (int k = 0; k < 3; ++k) {
    for (py::ssize_t i = 0; i < n; ++i) column[i] = p[3 * i + k];
    std::nth_element(column.begin(), column.begin() + half, column.end());
    median[k] = column[half];
  }
  std::vector<double> d2(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    const double dx = p[3 * i] - median[0], dy = p[3 * i + 1] - median[1],
                 dz = p[3 * i + 2] - median[2];
    d2[i] = (dx * dx + dy * dy) + dz * dz;
  }
  std::nth_element(d2.begin(), d2.begin() + half, d2.end());
  return std::max(std::sqrt(d2[half]), 1.0);
}

// image.depth_images: (images (B, 1, SIZE, SIZE) float32, normalized coords (B, P, 3), and
// the normalization's centre (B, 2) mm, scale (B,) 1/mm, z_near (B,) mm, z_span (B,) mm) of
// the points (B, P, 3) mm (NaN rows absent) seen through frames (B, 3, 3)
py::tuple depth_images(const Doubles& points, const Doubles& frames) {
  const auto [views, n] = views_of(points, frames, "frames");
  const double* p = points.data();
  const double* fr = frames.data();
  Doubles coords({views, n, py::ssize_t{3}});
  Doubles centre({views, py::ssize_t{2}});
  Doubles scale(views), z_near(views), z_span(views);
  py::array_t<float> images({views, py::ssize_t{1}, kSize, kSize});
  double* c = coords.mutable_data();
  float* img = images.mutable_data();
  std::fill(img, img + views * kSize * kSize, 0.0f);
  for (py::ssize_t b = 0; b < views; ++b) {
    const double* f = fr + b * 9;
    double* cb = c + b * n * 3;
    // image._local: (x f0 + y f1) + z f2 for each of the frame's rows
    for (py::ssize_t i = 0; i < n; ++i) {
      const double* q = p + (b * n + i) * 3;
      for (int r = 0; r < 3; ++r)
        cb[3 * i + r] = (q[0] * f[3 * r] + q[1] * f[3 * r + 1]) + q[2] * f[3 * r + 2];
    }
    // image._fit: the extent of the rows without NaN (numpy's nanmin / nanmax)
    double lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      lo[k] = hi[k] = kNaN;
      for (py::ssize_t i = 0; i < n; ++i) {
        const double x = cb[3 * i + k];
        if (std::isnan(x)) continue;
        if (std::isnan(lo[k]) || x < lo[k]) lo[k] = x;
        if (std::isnan(hi[k]) || x > hi[k]) hi[k] = x;
      }
    }
    const double ex = hi[0] - lo[0], ey = hi[1] - lo[1];
    double extent = std::isnan(ex) || std::isnan(ey) ? kNaN : std::max(ex, ey);
    if (!std::isnan(extent)) extent = std::max(extent, 1.0);
    const double cx = (lo[0] + hi[0]) / 2.0, cy = (lo[1] + hi[1]) / 2.0;
    const double s = (1.0 - 2.0 * kMargin) / extent;
    const double dz = hi[2] - lo[2];
    const double span = std::isnan(dz) ? kNaN : std::max(dz, 1.0);
    centre.mutable_data()[2 * b] = cx, centre.mutable_data()[2 * b + 1] = cy;
    scale.mutable_data()[b] = s, z_near.mutable_data()[b] = lo[2], z_span.mutable_data()[b] = span;
    // image._normalized, then image.render's 3x3 discs (the nearer value wins)
    float* ib = img + b * kSize * kSize;
    for (py::ssize_t i = 0; i < n; ++i) {
      double* q = cb + 3 * i;
      q[0] = 0.5 + (q[0] - cx) * s;
      q[1] = 0.5 + (q[1] - cy) * s;
      q[2] = kNear - (kNear - kFar) * ((q[2] - lo[2]) / span);
      if (!finite(q)) continue;
      // int64 truncation then clipping to [1, SIZE - 2], as numpy (clipped first: the same)
      const double lim = static_cast<double>(kSize - 2);
      const auto col = static_cast<py::ssize_t>(std::min(std::max(q[0] * kSize, 1.0), lim));
      const auto row = static_cast<py::ssize_t>(std::min(std::max(q[1] * kSize, 1.0), lim));
      const float value = static_cast<float>(q[2]);
      for (py::ssize_t dy = -1; dy <= 1; ++dy)
        for (py::ssize_t dx = -1; dx <= 1; ++dx) {
          float& px = ib[(row + dy) * kSize + col + dx];
          px = std::max(px, value);
        }
    }
  }
  return py::make_tuple(images, coords, centre, scale, z_near, z_span);
}

// matching.view_sqdist: (V, P, M) mm^2 from coords (V, P, 3) to the predicted markers
// (V, M, 3) float32, both normalized, with mm_per_unit (V, 3)
Doubles view_sqdist(const Doubles& coords, const Floats& predicted, const Doubles& mm_per_unit) {
  const auto cb = coords.request();
  check_points(cb, "coords");
  const auto pr = predicted.request();
  check_points(pr, "predicted");
  const py::ssize_t views = cb.shape[0], n = cb.shape[1], m = pr.shape[1];
  const auto sb = mm_per_unit.request();
  if (pr.shape[0] != views || sb.ndim != 2 || sb.shape[0] != views || sb.shape[1] != 3)
    throw std::invalid_argument("predicted (V, M, 3) and mm_per_unit (V, 3): one a view");
  const double* c = coords.data();
  const float* q = predicted.data();
  const double* s = mm_per_unit.data();
  Doubles out({views, n, m});
  double* d2 = out.mutable_data();
  for (py::ssize_t v = 0; v < views; ++v) {
    const double* sv = s + 3 * v;
    for (py::ssize_t i = 0; i < n; ++i) {
      const double* ci = c + (v * n + i) * 3;
      const double x = ci[0] * sv[0], y = ci[1] * sv[1], z = ci[2] * sv[2];
      double* row = d2 + (v * n + i) * m;
      for (py::ssize_t j = 0; j < m; ++j) {
        const float* qj = q + (v * m + j) * 3;
        const double dx = x - static_cast<double>(qj[0]) * sv[0];
        const double dy = y - static_cast<double>(qj[1]) * sv[1];
        const double dz = z - static_cast<double>(qj[2]) * sv[2];
        row[j] = (dx * dx + dy * dy) + dz * dz;
      }
    }
  }
  return out;
}

// The strict minimum of n values a stride apart: its index, or -1 when tied
py::ssize_t strict_min(const double* a, py::ssize_t n, py::ssize_t stride) {
  py::ssize_t at = -1;
  double best = std::numeric_limits<double>::infinity(), second = best;
  for (py::ssize_t i = 0; i < n; ++i) {
    const double x = a[i * stride];
    if (x < best) second = best, best = x, at = i;
    else if (x < second) second = x;
  }
  return second > best ? at : -1;
}

// matching.assign's costs (N, M) mm^2 from the squared distances d2 (N, M) mm^2 of points to
// markers: capped at the gate gate2 mm^2, and the pinned labels known (N,) (-1 free; None:
// none) forced (their rows and columns forbidden but for their own pair, which costs 0)
std::vector<double> assign_costs(const double* d, py::ssize_t n, py::ssize_t m, double gate2,
                                 const std::int64_t* pin) {
  std::vector<double> cost(d, d + n * m);
  for (double& c : cost) c = std::min(c, gate2);  // numpy's minimum: NaN stays NaN
  if (!pin) return cost;
  for (py::ssize_t i = 0; i < n; ++i) {
    if (pin[i] < 0) continue;
    if (pin[i] >= m) throw std::invalid_argument("a known label beyond the markers");
    for (py::ssize_t r = 0; r < n; ++r) cost[r * m + pin[i]] = kForbidden;
  }
  for (py::ssize_t i = 0; i < n; ++i)
    if (pin[i] >= 0) std::fill(cost.begin() + i * m, cost.begin() + (i + 1) * m, kForbidden);
  for (py::ssize_t i = 0; i < n; ++i)
    if (pin[i] >= 0) cost[i * m + pin[i]] = 0.0;
  return cost;
}

// The assignment's one obvious answer, each row's column (-1 none), or empty: when every
// row's cheapest column is strict and no two rows choose the same one (the columns' choices
// of rows, with more rows than columns), taking them is the one optimal assignment, the one
// scipy's linear_sum_assignment returns. Not with a tie, two rows after one column, or a
// cost that is not finite (scipy's to judge: it refuses NaN and -inf).
std::vector<py::ssize_t> obvious_columns(const std::vector<double>& cost, py::ssize_t n,
                                         py::ssize_t m) {
  for (double c : cost)
    if (!std::isfinite(c)) return {};
  std::vector<py::ssize_t> col(n, -1);
  if (n <= m) {
    std::vector<char> taken(m, 0);
    for (py::ssize_t i = 0; i < n; ++i) {
      const py::ssize_t j = strict_min(cost.data() + i * m, m, 1);
      if (j < 0 || taken[j]) return {};
      taken[j] = 1, col[i] = j;
    }
  } else {
    for (py::ssize_t j = 0; j < m; ++j) {
      const py::ssize_t i = strict_min(cost.data() + j, n, m);
      if (i < 0 || col[i] >= 0) return {};
      col[i] = j;
    }
  }
  return col;
}

// matching.assign's labels (N,) and cost (the chosen costs summed in row order, as numpy
// sums scipy's pairs) given each row's column (-1 none): a pair beyond the gate leaves its
// point unlabeled, unless pinned
py::tuple assigned_labels(const double* d, const double* cost, py::ssize_t n,
                          py::ssize_t m, const std::vector<py::ssize_t>& col, double gate2,
                          const std::int64_t* pin) {
  Indices labels(n);
  std::int64_t* out = labels.mutable_data();
  std::vector<double> chosen;
  for (py::ssize_t i = 0; i < n; ++i) {
    out[i] = -1;
    const py::ssize_t j = col[i];
    if (j < 0) continue;
    chosen.push_back(cost[i * m + j]);
    if (d[i * m + j] <= gate2 || (pin && pin[i] >= 0)) out[i] = j;
  }
  return py::make_tuple(labels, numpy_sum::sum(chosen.data(), chosen.size()));
}

const std::int64_t* pins(const std::optional<Indices>& known, py::ssize_t n) {
  if (!known) return nullptr;
  if (known->ndim() != 1 || known->shape(0) != n)
    throw std::invalid_argument("known must have shape (N,)");
  return known->data();
}

// matching.assign up to scipy: (labels (N,), cost) where the assignment has one obvious
// answer (obvious_columns), else (None, costs (N, M) for scipy's linear_sum_assignment)
py::tuple assignment(const Doubles& d2, double gate2, const std::optional<Indices>& known) {
  if (d2.ndim() != 2) throw std::invalid_argument("d2 must have shape (N, M)");
  const py::ssize_t n = d2.shape(0), m = d2.shape(1);
  const std::int64_t* pin = pins(known, n);
  std::vector<double> cost = assign_costs(d2.data(), n, m, gate2, pin);
  const std::vector<py::ssize_t> col = obvious_columns(cost, n, m);
  if (!col.empty() || n == 0) return assigned_labels(d2.data(), cost.data(), n, m, col, gate2, pin);
  Doubles out({n, m});
  std::copy(cost.begin(), cost.end(), out.mutable_data());
  return py::make_tuple(py::none(), out);
}

// matching.assign after scipy: (labels (N,), cost) from scipy's pairs rows, cols
py::tuple assignment_of(const Doubles& d2, const Doubles& cost, const Indices& rows,
                        const Indices& cols, double gate2, const std::optional<Indices>& known) {
  if (d2.ndim() != 2 || cost.ndim() != 2 || cost.shape(0) != d2.shape(0) ||
      cost.shape(1) != d2.shape(1) || rows.ndim() != 1 || cols.ndim() != 1 ||
      rows.shape(0) != cols.shape(0))
    throw std::invalid_argument("d2, cost (N, M) and pairs rows, cols (K,) expected");
  const py::ssize_t n = d2.shape(0), m = d2.shape(1);
  std::vector<py::ssize_t> col(n, -1);
  for (py::ssize_t k = 0; k < rows.shape(0); ++k) {
    const auto i = rows.data()[k], j = cols.data()[k];
    if (i < 0 || i >= n || j < 0 || j >= m) throw std::invalid_argument("a pair out of range");
    col[i] = j;
  }
  return assigned_labels(d2.data(), cost.data(), n, m, col, gate2, pins(known, n));
}

}  // namespace

PYBIND11_MODULE(_view_kernel, m) {
  m.doc() = "The labeler's per-view arithmetic (bridge.labeling), numpy's to the bit";
  m.def("palm_frames", &palm_frames, py::arg("points"), py::arg("triads"));
  m.def("centred_covariances", &centred_covariances, py::arg("points"),
        py::arg("directions") = py::none());
  m.def("oriented_frames", &oriented_frames, py::arg("centred"), py::arg("vecs"),
        py::arg("directions") = py::none());
  m.def("depth_images", &depth_images, py::arg("points"), py::arg("frames"));
  m.def("triangle_errors", &triangle_errors, py::arg("triangles"), py::arg("template"),
        py::arg("lo"), py::arg("hi"));
  m.def("distances_mm", &distances_mm, py::arg("targets"), py::arg("points"));
  m.def("hand_radius_mm", &hand_radius_mm, py::arg("points"));
  m.def("view_sqdist", &view_sqdist, py::arg("coords"), py::arg("predicted"),
        py::arg("mm_per_unit"));
  m.def("assignment", &assignment, py::arg("d2"), py::arg("gate2"),
        py::arg("known") = py::none());
  m.def("assignment_of", &assignment_of, py::arg("d2"), py::arg("cost"), py::arg("rows"),
        py::arg("cols"), py::arg("gate2"), py::arg("known") = py::none());
}
