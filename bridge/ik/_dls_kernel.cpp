// The damped least-squares iteration of bridge/ik/solver.py, compiled against Pinocchio's C++
// headers: the same algorithm step for step, without the Python overhead around each
// Pinocchio call (about 60-100 us per iteration in Python, under 10 us here); `solve` also
// returns everything the solver's result keeps, and plausibility_scores computes the numbers
// of bridge/ik/plausibility.py's check, numpy's to the bit.
//
// Units and frames are the Python solver's: metres, radians, the canonical right-hand model in
// the tracker's right-handed world frame, quaternions (x, y, z, w). The kernel owns its own
// pinocchio::Model, rebuilt from the joint and frame tables that bridge/ik/solver.py reads off
// the Python model; the solver checks at construction that both give the same placements.
// Header-only Pinocchio: nothing links against the pin wheel's libraries.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace py = pybind11;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Matrix4dRow = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;

namespace {

constexpr double kHalfPi = static_cast<double>(EIGEN_PI) / 2;

pinocchio::SE3 to_se3(const Matrix4dRow& h) {
  return pinocchio::SE3(h.topLeftCorner<3, 3>(), h.topRightCorner<3, 1>());
}

class DlsKernel {
 public:
  // joint_types[i] for joints 1..n: "FreeFlyer", "RX", "RY", "RZ" or "RevoluteUnaligned"
  // (axis in axes row i); parents and placements (parent joint frame to joint frame) alike.
  // Frames: parent joint and placement (parent joint frame to frame); ids follow the order.
  DlsKernel(const std::vector<std::string>& joint_types, const std::vector<int>& parents,
            const RowMatrixXd& axes, const std::vector<Matrix4dRow>& placements,
            const std::vector<int>& frame_parents,
            const std::vector<Matrix4dRow>& frame_placements, const std::vector<int>& marker_frames,
            const RowMatrixXd& support, const VectorXd& lower, const VectorXd& upper,
            const std::vector<int>& abduction_v, const std::vector<int>& flexion_v,
            const VectorXd& abduction_limit, const std::vector<int>& output_frames)
      : marker_frames_(marker_frames), output_frames_(output_frames), support_(support),
        lower_(lower), upper_(upper), abd_v_(abduction_v), flex_v_(flexion_v),
        abd_limit_(abduction_limit) {
    if (joint_types.size() != parents.size() || joint_types.size() != placements.size() ||
        static_cast<Index>(joint_types.size()) != axes.rows() || axes.cols() != 3)
      throw std::invalid_argument("joint tables disagree in length");
    for (size_t i = 0; i < joint_types.size(); ++i) {
      const std::string& t = joint_types[i];
      const std::string name = "j" + std::to_string(i + 1);
      const pinocchio::SE3 m = to_se3(placements[i]);
      if (t == "FreeFlyer")
        model_.addJoint(parents[i], pinocchio::JointModelFreeFlyer(), m, name);
      else if (t == "RX")
        model_.addJoint(parents[i], pinocchio::JointModelRX(), m, name);
      else if (t == "RY")
        model_.addJoint(parents[i], pinocchio::JointModelRY(), m, name);
      else if (t == "RZ")
        model_.addJoint(parents[i], pinocchio::JointModelRZ(), m, name);
      else if (t == "RevoluteUnaligned")
        model_.addJoint(parents[i],
                        pinocchio::JointModelRevoluteUnaligned(Eigen::Vector3d(axes.row(i))), m,
                        name);
      else
        throw std::invalid_argument("unsupported joint type " + t);
    }
    if (frame_parents.size() != frame_placements.size())
      throw std::invalid_argument("frame tables disagree in length");
    // a fresh model already has the universe frame (id 0), so the given frames (the Python
    // model's, universe included) get other ids here: the kernel keeps its own id table
    for (size_t f = 0; f < frame_parents.size(); ++f) {
      frame_ids_.push_back(static_cast<int>(model_.addFrame(
          pinocchio::Frame("f" + std::to_string(f), frame_parents[f], to_se3(frame_placements[f]),
                           pinocchio::OP_FRAME))));
    }
    for (int f : marker_frames_) check_frame(f);
    for (int f : output_frames_) check_frame(f);
    const Index nv = model_.nv;
    if (support_.rows() != static_cast<Index>(marker_frames_.size()) || support_.cols() != nv)
      throw std::invalid_argument("support must be (markers, nv)");
    for (Index r = 0; r < support_.rows(); ++r) {  // the velocities that move each marker
      std::vector<Index> cols;
      for (Index c = 0; c < nv; ++c)
        if (support_(r, c) != 0.0) cols.push_back(c);
      support_cols_.push_back(cols);
    }
    if (lower_.size() != nv - 6 || upper_.size() != nv - 6)
      throw std::invalid_argument("limits must have nv - 6 entries");
    if (abd_v_.size() != flex_v_.size() || abd_limit_.size() != static_cast<Index>(abd_v_.size()))
      throw std::invalid_argument("abduction and flexion tables disagree in length");
    for (size_t i = 0; i < abd_v_.size(); ++i)  // velocity indices of finger joints
      if (abd_v_[i] < 6 || abd_v_[i] >= nv || flex_v_[i] < 6 || flex_v_[i] >= nv)
        throw std::out_of_range("abduction or flexion index out of range");
    data_ = pinocchio::Data(model_);
  }

  int nq() const { return model_.nq; }
  int nv() const { return model_.nv; }

  // Damped least squares from q towards the observed markers obs (K, 3), metres, of the markers
  // `visible` (K indices into the marker set). normal: J-independent part of the normal matrix
  // (damping and DIP-PIP ties, nv x nv); tie_ata its tie block (nv - 6 square). Returns q, the
  // final marker errors (K, 3) and the iterations, like IKSolver._iterate.
  std::tuple<VectorXd, RowMatrixXd, int> iterate(VectorXd q, const RowMatrixXd& obs,
                                                 const std::vector<int>& visible,
                                                 const MatrixXd& normal, const MatrixXd& tie_ata,
                                                 double tolerance, double w_af, int max_it) {
    const Index nv = model_.nv, nq = model_.nq, na = nv - 6;
    const Index k = static_cast<Index>(visible.size());
    if (q.size() != nq) throw std::invalid_argument("q must have nq entries");
    if (obs.rows() != k || obs.cols() != 3) throw std::invalid_argument("obs must be (K, 3)");
    if (normal.rows() != nv || normal.cols() != nv || tie_ata.rows() != na ||
        tie_ata.cols() != na)
      throw std::invalid_argument("normal must be (nv, nv) and tie_ata (nv - 6, nv - 6)");
    if (k == 0) throw std::invalid_argument("no visible markers");
    if (max_it < 0) throw std::invalid_argument("max_it must be >= 0");
    for (int v : visible)
      if (v < 0 || v >= static_cast<int>(marker_frames_.size()))
        throw std::out_of_range("visible marker index out of range");
    RowMatrixXd e(k, 3);
    MatrixXd a(nv, nv);
    VectorXd g(nv), dq(nv), q_next(nq);
    // each marker's Jacobian (3 x its support: the wrist and its finger's joints), column
    // blocks of the stacked Jacobian that is zero elsewhere; the normal matrix and the
    // gradient are summed block by block instead of through the mostly zero (3K x nv) matrix
    std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> jac(k);
    std::vector<Index> blocked;
    blocked.reserve(na);
    int it = 0;
    while (true) {
      if (it == max_it)  // the last pass only needs the placements for the final errors
        pinocchio::forwardKinematics(model_, data_, q);
      else
        pinocchio::computeJointJacobians(model_, data_, q);
      pinocchio::updateFramePlacements(model_, data_);
      for (Index r = 0; r < k; ++r)
        e.row(r) = obs.row(r) - data_.oMf[marker_frame(visible[r])].translation().transpose();
      if (it == max_it) return {q, e, it};
      a = normal;
      g.setZero();
      for (Index r = 0; r < k; ++r) {
        const Eigen::Vector3d p = data_.oMf[marker_frame(visible[r])].translation();
        const Eigen::Vector3d er = e.row(r).transpose();
        const std::vector<Index>& cols = support_cols_[visible[r]];
        const Index s = static_cast<Index>(cols.size());
        auto& jr = jac[r];
        jr.resize(3, s);
        for (Index j = 0; j < s; ++j) {  // the velocity of a point moving with the joint: v - p x w
          const auto col = data_.J.col(cols[j]);
          jr.col(j) = col.head<3>() - p.cross(col.tail<3>());
        }
        for (Index i = 0; i < s; ++i) {
          g[cols[i]] += jr.col(i).dot(er);
          for (Index j = 0; j < s; ++j) a(cols[i], cols[j]) += jr.col(i).dot(jr.col(j));
        }
      }
      g.tail(na).noalias() -= tie_ata * q.tail(na);
      if (w_af != 0.0) abduction_flexion_prior(q, a, g, w_af);
      const auto ang = q.tail(na);
      dq = spd_solve(a, g);
      blocked.clear();
      for (Index j = 0; j < na; ++j)
        if ((ang[j] <= lower_[j] && dq[6 + j] < 0) || (ang[j] >= upper_[j] && dq[6 + j] > 0))
          blocked.push_back(6 + j);
      if (!blocked.empty()) {  // at a limit, stepping outwards: frozen for this step
        for (Index b : blocked) {
          a.row(b).setZero();
          a.col(b).setZero();
          g[b] = 0.0;
          a(b, b) = 1.0;
        }
        dq = spd_solve(a, g);
      }
      pinocchio::integrate(model_, q, dq, q_next);
      for (Index j = 0; j < na; ++j) {
        q_next[7 + j] = std::min(std::max(q_next[7 + j], lower_[j]), upper_[j]);
        dq[6 + j] = q_next[7 + j] - q[7 + j];  // the step the limits let through
      }
      q = q_next;
      ++it;
      // how far the step moves each marker; NaN never converges, as in Python (NaN < tol is
      // false)
      double moved = 0.0;
      bool finite = true;
      for (Index r = 0; r < k; ++r) {
        const std::vector<Index>& cols = support_cols_[visible[r]];
        Eigen::Vector3d step = Eigen::Vector3d::Zero();
        for (size_t j = 0; j < cols.size(); ++j) step += jac[r].col(j) * dq[cols[j]];
        finite = finite && step.allFinite();
        moved = std::max(moved, step.cwiseAbs().maxCoeff());
      }
      if (finite && moved < tolerance) max_it = it;
    }
  }

  // iterate, then everything IKSolver.solve keeps of it, in one call: the final q; each
  // marker's error (M,) mm, 0 where not visible, and their RMS over the K visible (mm); whether
  // q is finite; the iterations; the wrist position (3,) m and unit quaternion (4,) xyzw; the
  // joint angles (nv - 6,) rad; and outputs(mirror). mirror: a left hand, the wrist mirrored
  // too (x -> -x; quaternion (x, -y, -z, w)).
  py::tuple solve(const VectorXd& q0, const RowMatrixXd& obs, const std::vector<int>& visible,
                  const MatrixXd& normal, const MatrixXd& tie_ata, double tolerance, double w_af,
                  int max_it, bool mirror) {
    auto [q, e, it] = iterate(q0, obs, visible, normal, tie_ata, tolerance, w_af, max_it);
    VectorXd err = VectorXd::Zero(static_cast<Index>(marker_frames_.size()));
    for (size_t r = 0; r < visible.size(); ++r)
      err[visible[r]] = std::sqrt(e.row(static_cast<Index>(r)).squaredNorm()) * 1e3;
    const double rms = std::sqrt(err.squaredNorm() / static_cast<double>(visible.size()));
    Eigen::Vector3d wrist_p = q.head<3>();
    Eigen::Vector4d wrist_q = q.segment<4>(3) / std::sqrt(q.segment<4>(3).squaredNorm());
    if (mirror) {
      wrist_p[0] *= -1.0;
      wrist_q[1] *= -1.0;
      wrist_q[2] *= -1.0;
    }
    VectorXd angles = q.tail(model_.nv - 6);
    auto [pos, quat, markers] = outputs(mirror);
    return py::make_tuple(q, err, rms, q.allFinite(), it, wrist_p, wrist_q, angles, pos, quat,
                          markers);
  }

  // Forward kinematics of q into the kernel's placements (not needed right after iterate).
  void forward(const VectorXd& q) {
    if (q.size() != model_.nq) throw std::invalid_argument("q must have nq entries");
    pinocchio::framesForwardKinematics(model_, data_, q);
  }

  // Positions (n, 3), metres, of the given frames (indices into the frame tables).
  RowMatrixXd positions(const std::vector<int>& frames) const {
    RowMatrixXd out(frames.size(), 3);
    for (size_t i = 0; i < frames.size(); ++i)
      out.row(i) = data_.oMf[checked(frames[i])].translation().transpose();
    return out;
  }

  // The solve's outputs from the current placements: positions (n, 3), metres, and
  // orientations (n, 4) of the output frames given at construction (the OpenXR joints), and
  // every marker's place (M, 3) in millimetres; mirror: x -> -x (quaternions (x, -y, -z, w)),
  // a left hand's outputs from the canonical right-hand model, as IKSolver._pose did in numpy.
  std::tuple<RowMatrixXd, RowMatrixXd, RowMatrixXd> outputs(bool mirror) const {
    RowMatrixXd pos = positions(output_frames_), quat = orientations(output_frames_);
    RowMatrixXd markers(marker_frames_.size(), 3);
    for (size_t i = 0; i < marker_frames_.size(); ++i)
      markers.row(i) = data_.oMf[marker_frame(static_cast<int>(i))].translation().transpose() *
                       1e3;
    if (mirror) {
      pos.col(0) *= -1.0;
      quat.col(1) *= -1.0;
      quat.col(2) *= -1.0;
      markers.col(0) *= -1.0;
    }
    return {pos, quat, markers};
  }

  // Orientations (n, 4) of the given frames as unit quaternions (x, y, z, w), w >= 0.
  RowMatrixXd orientations(const std::vector<int>& frames) const {
    RowMatrixXd out(frames.size(), 4);
    for (size_t i = 0; i < frames.size(); ++i) {
      Eigen::Quaterniond quat(data_.oMf[checked(frames[i])].rotation());
      quat.normalize();
      if (quat.w() < 0) quat.coeffs() *= -1.0;
      out.row(i) = quat.coeffs().transpose();  // Eigen stores (x, y, z, w)
    }
    return out;
  }

 private:
  int marker_frame(int marker) const { return frame_ids_[marker_frames_[marker]]; }

  void check_frame(int f) const {
    if (f < 0 || f >= static_cast<int>(frame_ids_.size()))
      throw std::out_of_range("frame index out of range");
  }

  int checked(int f) const {
    check_frame(f);
    return frame_ids_[f];
  }

  static VectorXd spd_solve(const MatrixXd& a, const VectorXd& b) {
    Eigen::LLT<MatrixXd> llt(a);
    if (llt.info() == Eigen::Success) return llt.solve(b);
    return a.completeOrthogonalDecomposition().solve(b);  // least squares, like lstsq
  }

  // Soft wall: MCP abduction beyond its limit times cos(flexion) costs w per radian
  // (IKSolver._abduction_flexion_prior).
  void abduction_flexion_prior(const VectorXd& q, MatrixXd& a, VectorXd& g, double w) const {
    for (size_t i = 0; i < abd_v_.size(); ++i) {
      const Index ia = abd_v_[i], jf = flex_v_[i];
      const double abd = q[ia + 1], flex = q[jf + 1];
      const double fc = std::min(std::max(flex, 0.0), kHalfPi);
      const double over = std::abs(abd) - abd_limit_[i] * std::cos(fc);
      if (!(over > 0)) continue;
      const bool bent = flex > 0 && flex < kHalfPi;
      const double r = w * over;
      const double ja = w * ((abd > 0) - (abd < 0));
      const double jfl = bent ? w * abd_limit_[i] * std::sin(fc) : 0.0;
      a(ia, ia) += ja * ja;
      a(jf, jf) += jfl * jfl;
      a(ia, jf) += ja * jfl;
      a(jf, ia) += ja * jfl;
      g[ia] -= ja * r;
      g[jf] -= jfl * r;
    }
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  std::vector<int> frame_ids_;
  std::vector<int> marker_frames_;
  std::vector<int> output_frames_;  // the OpenXR joints' frames, for outputs()
  RowMatrixXd support_;
  std::vector<std::vector<Index>> support_cols_;  // per marker: the velocities that move it
  VectorXd lower_, upper_;
  std::vector<int> abd_v_, flex_v_;
  VectorXd abd_limit_;
};

// numpy's argmax of a[0..n): the first largest entry, or the first NaN (-1 when n is 0)
Index argmax(const double* a, Index n) {
  Index best = n ? 0 : -1;
  for (Index i = 0; i < n; ++i) {
    if (std::isnan(a[i])) return i;
    if (a[i] > a[best]) best = i;
  }
  return best;
}

// The numbers behind bridge.ik.plausibility.check_plausibility, as its numpy computes them:
// err, sigma (M,) mm, a solve's marker errors and their usual residuals; tie (T,) rad, its DIP
// ties; and, for the temporal tests, the previous solve's visible (M,) and errors (M,) with
// `visible` and the usual rises `increase` (M,) mm (all four empty: no previous solve), and
// q, prev_q, limits (J,) rad (empty: no previous pose). Returns (worst marker, its error mm,
// its sigma score, the largest DIP tie in degrees, the marker whose residual rose most
// (-1: none seen in both), that rise in units of its usual rise and in mm, the joint that
// moved most (-1: none) and that move as a fraction of its limit).
using Mask = py::array_t<bool, py::array::c_style | py::array::forcecast>;

py::tuple plausibility_scores(const VectorXd& err, const VectorXd& sigma, const VectorXd& tie,
                              const Mask& visible, const VectorXd& increase,
                              const Mask& prev_visible, const VectorXd& prev_err,
                              const VectorXd& q, const VectorXd& prev_q,
                              const VectorXd& limits) {
  const Index m = err.size();
  if (sigma.size() != m) throw std::invalid_argument("err and sigma must have M entries");
  VectorXd scores = err.array() / sigma.array();
  const Index worst = argmax(scores.data(), m);
  double tie_max = 0.0;
  if (tie.size()) {
    VectorXd a = tie.cwiseAbs();
    tie_max = a[argmax(a.data(), a.size())] * (180.0 / 3.141592653589793);  // math.degrees
  }
  Index k_rise = -1;
  double rise_score = 0.0, rise_mm = 0.0;
  if (prev_err.size() != 0) {
    if (visible.ndim() != 1 || visible.shape(0) != m || prev_visible.ndim() != 1 ||
        prev_visible.shape(0) != m ||
        increase.size() != m || prev_err.size() != m)
      throw std::invalid_argument("visible, increase and the previous solve must have M entries");
    VectorXd rise = err - prev_err, z(m);
    bool any = false;
    for (Index i = 0; i < m; ++i) {
      const bool both = visible.data()[i] && prev_visible.data()[i];
      any = any || both;
      z[i] = both ? rise[i] / increase[i] : -INFINITY;
    }
    if (any) {
      k_rise = argmax(z.data(), m);
      rise_score = z[k_rise];
      rise_mm = rise[k_rise];
    }
  }
  Index j = -1;
  double change = 0.0;
  if (prev_q.size()) {
    if (q.size() != prev_q.size() || limits.size() != q.size())
      throw std::invalid_argument("q, prev_q and limits must have J entries");
    VectorXd frac = (q - prev_q).cwiseAbs().array() / limits.array();
    j = argmax(frac.data(), frac.size());
    change = frac[j];
  }
  return py::make_tuple(worst, m ? err[worst] : 0.0, m ? scores[worst] : 0.0, tie_max, k_rise,
                        rise_score, rise_mm, j, change);
}

}  // namespace

PYBIND11_MODULE(_dls_kernel, m) {
  m.doc() = "The IK solver's damped least-squares iteration and the plausibility check's numbers, "
            "compiled (bridge/ik/solver.py, bridge/ik/plausibility.py).";
  py::class_<DlsKernel>(m, "DlsKernel")
      .def(py::init<const std::vector<std::string>&, const std::vector<int>&, const RowMatrixXd&,
                    const std::vector<Matrix4dRow>&, const std::vector<int>&,
                    const std::vector<Matrix4dRow>&, const std::vector<int>&, const RowMatrixXd&,
                    const VectorXd&, const VectorXd&, const std::vector<int>&,
                    const std::vector<int>&, const VectorXd&, const std::vector<int>&>(),
           py::arg("joint_types"), py::arg("parents"), py::arg("axes"), py::arg("placements"),
           py::arg("frame_parents"), py::arg("frame_placements"), py::arg("marker_frames"),
           py::arg("support"), py::arg("lower"), py::arg("upper"), py::arg("abduction_v"),
           py::arg("flexion_v"), py::arg("abduction_limit"), py::arg("output_frames"))
      .def_property_readonly("nq", &DlsKernel::nq)
      .def_property_readonly("nv", &DlsKernel::nv)
      .def("iterate", &DlsKernel::iterate, py::arg("q"), py::arg("obs"), py::arg("visible"),
           py::arg("normal"), py::arg("tie_ata"), py::arg("tolerance"), py::arg("w_af"),
           py::arg("max_it"))
      .def("solve", &DlsKernel::solve, py::arg("q"), py::arg("obs"), py::arg("visible"),
           py::arg("normal"), py::arg("tie_ata"), py::arg("tolerance"), py::arg("w_af"),
           py::arg("max_it"), py::arg("mirror"))
      .def("forward", &DlsKernel::forward, py::arg("q"))
      .def("positions", &DlsKernel::positions, py::arg("frames"))
      .def("orientations", &DlsKernel::orientations, py::arg("frames"))
      .def("outputs", &DlsKernel::outputs, py::arg("mirror"));
  m.def("plausibility_scores", &plausibility_scores, py::arg("err"), py::arg("sigma"),
        py::arg("tie"), py::arg("visible"), py::arg("increase"), py::arg("prev_visible"),
        py::arg("prev_err"), py::arg("q"), py::arg("prev_q"), py::arg("limits"));
}
