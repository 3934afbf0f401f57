#pragma once
/// @file
/// The viewpoint space V of the paper (Torabi & Gupta 2012, section 3.3) and its dense vote
/// tensor: m concentric spheres of 32 x 32 viewpoint positions, and at each position 32 x 32
/// orientations of the scanner axis, m * 32^4 viewpoints in all (4.19 million for m = 4).
///
/// Parameterisation (world frame W, metres, radians):
///  - Spheres: s in [0, m), radius radii_m[s], all centred on centre_W (the object box centre).
///  - Positions: polar index ip in [0, 32) and azimuth index jp in [0, 32) split the sphere into
///    uniform bins of theta (from +z_W) and phi (from +x_W toward +y_W):
///      theta(ip) = (ip + 0.5) * pi / 32,   phi(jp) = (jp + 0.5) * 2 pi / 32,
///    and the viewpoint position is the patch centre
///      position_W(s, ip, jp) = centre_W + radii_m[s] * (sin theta cos phi, sin theta sin phi, cos
///      theta).
///  - Orientations: (io, jo) with the same binning of the unit sphere; the orientation is the
///    scanner axis (+z_S, the direction it looks along) at the bin centre,
///      axis_W(io, jo) = (sin theta(io) cos phi(jo), sin theta(io) sin phi(jo), cos theta(io)).
///    Roll about the axis is immaterial: the field of view is treated as a cone around the axis.
///  - Flat layout (ViewTensor::index() is its single definition), jo fastest:
///      index = (((s * 32 + ip) * 32 + jp) * 32 + io) * 32 + jo,
///    so the 1024 orientations of one position are contiguous, and a position's flat index
///    position_index(s, ip, jp) = (s * 32 + ip) * 32 + jp is index / 1024.
///
/// The tables of positions and axes are computed once, in double precision, from the formulas
/// above (std::sin / std::cos of the bin centres); every user reads them, so all agree exactly.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "schemas/pose.h"
#include "schemas/scanner_config.h"

namespace insitu {

/// Bins per angle of both the position and the orientation grids (the paper's 32).
inline constexpr int kViewBins = 32;
/// Orientations per position, 32 * 32.
inline constexpr int kViewOrientations = kViewBins * kViewBins;

/// The default sphere radii for an object box and a scanner: the paper's 30/40/50/60 cm (section
/// 6.1, used there for the chair, the table and the mug alike), with the outer spheres pushed
/// beyond a box too large for them. With h the box's half-diagonal and m = count:
///   r_0 = max(0.30, min_range_m + 0.10),
///   r_k = max(r_0 + 0.10 k,  min_range_m + h + 0.01 + 0.10 (k - 1))   (k = 1 .. m - 1),
/// (for m = 1 the one sphere is max(r_0, min_range_m + h + 0.01)), each then clamped to at most
/// scanner.max_range_m (radii may repeat after clamping). For a box that fits inside the paper's
/// spheres (the mug, the table) these are the paper's radii. For a larger one (the chair: 0.30,
/// 0.64, 0.74, 0.84 m) spheres 1 .. m-1 lie wholly beyond the box and its minimum range, 10 cm
/// apart, and see every side of the object from outside, while the inner sphere stays at the
/// paper's 30 cm: its positions may lie inside the box, between the object's parts (under the
/// chair's seat, between its legs, where the paper's robot took scans; section 6.2). A position
/// inside the object is no loss: the vote kernel skips occupied positions, and a viewpoint votes
/// only for targets beyond its minimum range. (Spreading all four evenly from 0.30 m to the box,
/// 0.30/0.41/0.53/0.64 m for the chair, put most viewpoints where the arm cannot go: 0.50-0.55
/// coverage of the chair on seeds 1-3, against 0.60-0.62 with these.)
std::vector<double> default_sphere_radii_m(const Aabb& object_bbox, const ScannerConfig& scanner,
                                           int count = 4);

/// Which viewpoint of V: sphere, position bins and orientation bins.
struct ViewIndex {
  int s = 0;   ///< sphere, [0, m)
  int ip = 0;  ///< position polar bin, [0, 32)
  int jp = 0;  ///< position azimuth bin, [0, 32)
  int io = 0;  ///< orientation polar bin, [0, 32)
  int jo = 0;  ///< orientation azimuth bin, [0, 32)
  bool operator==(const ViewIndex&) const = default;
};

/// A viewpoint with its votes (the number of target patches it sees), position and axis.
struct Viewpoint {
  int s = 0, ip = 0, jp = 0, io = 0, jo = 0;
  std::uint32_t votes = 0;
  std::size_t flat_index = 0;                            ///< ViewTensor::index(s, ip, jp, io, jo)
  Eigen::Vector3d position_W = Eigen::Vector3d::Zero();  ///< metres, world frame
  Eigen::Vector3d axis_W = Eigen::Vector3d::UnitZ();     ///< unit scanner +z, world frame
};

/// The geometry of V: the spheres' centre and radii and the position and axis tables (see the
/// file comment for the parameterisation).
class ViewSpace {
 public:
  ViewSpace() : ViewSpace(Eigen::Vector3d::Zero(), {1.0}) {}
  /// @throws std::invalid_argument if radii_m is empty or a radius is not finite and > 0, or
  /// centre_W is not finite.
  ViewSpace(const Eigen::Vector3d& centre_W, std::vector<double> radii_m);
  /// Spheres centred on object_bbox's centre with default_sphere_radii_m(object_bbox, scanner).
  static ViewSpace for_object(const Aabb& object_bbox, const ScannerConfig& scanner,
                              int sphere_count = 4);

  const Eigen::Vector3d& centre_W() const { return centre_W_; }
  const std::vector<double>& radii_m() const { return radii_m_; }
  int sphere_count() const { return static_cast<int>(radii_m_.size()); }
  /// m * 32 * 32 positions.
  std::size_t position_count() const { return radii_m_.size() * kViewBins * kViewBins; }
  /// m * 32^4 viewpoints.
  std::size_t size() const { return position_count() * kViewOrientations; }

  /// Bin centres, radians: theta (from +z) of polar bin i, phi (from +x toward +y) of azimuth bin
  /// j.
  static double theta_rad(int i) { return (i + 0.5) * kPi / kViewBins; }
  static double phi_rad(int j) { return (j + 0.5) * 2.0 * kPi / kViewBins; }

  /// (s * 32 + ip) * 32 + jp.
  static std::size_t position_index(int s, int ip, int jp) {
    return (static_cast<std::size_t>(s) * kViewBins + ip) * kViewBins + jp;
  }
  /// Position of viewpoint position (s, ip, jp), world frame, metres (a table lookup).
  Eigen::Vector3d position_W(int s, int ip, int jp) const {
    return positions_W_.col(static_cast<Eigen::Index>(position_index(s, ip, jp)));
  }
  /// All positions, 3 x position_count() doubles, column position_index(s, ip, jp).
  const Eigen::Matrix3Xd& positions_W() const { return positions_W_; }

  /// io * 32 + jo.
  static int orientation_index(int io, int jo) { return io * kViewBins + jo; }
  /// Unit scanner axis of orientation (io, jo), world frame (a table lookup).
  static Eigen::Vector3d axis_W(int io, int jo) { return axes_W().col(orientation_index(io, jo)); }
  /// All axes, 3 x 1024 doubles, column orientation_index(io, jo).
  static const Eigen::Matrix3Xd& axes_W();

  /// The viewpoint at `index` with `votes`, its position and axis filled in.
  Viewpoint viewpoint(const ViewIndex& index, std::uint32_t votes) const;

 private:
  Eigen::Vector3d centre_W_;
  std::vector<double> radii_m_;
  Eigen::Matrix3Xd positions_W_;
};

/// The dense vote buffer over V: one uint32 counter per viewpoint, the number of target
/// patches it sees. One flat contiguous vector of sphere_count * 32^4 counters (16.8 MB for
/// m = 4) in the layout of index(), the one definition of it. A new tensor is all zero.
/// Spans into votes() stay valid for the tensor's lifetime (it never resizes after construction).
class ViewTensor {
 public:
  ViewTensor() = default;
  explicit ViewTensor(int sphere_count)
      : sphere_count_(sphere_count),
        votes_(static_cast<std::size_t>(sphere_count) * kViewBins * kViewBins * kViewOrientations,
               0u) {}

  int sphere_count() const { return sphere_count_; }
  std::size_t size() const { return votes_.size(); }

  /// The layout: (((s * 32 + ip) * 32 + jp) * 32 + io) * 32 + jo.
  static std::size_t index(int s, int ip, int jp, int io, int jo) {
    return (((static_cast<std::size_t>(s) * kViewBins + ip) * kViewBins + jp) * kViewBins + io) *
               kViewBins +
           jo;
  }
  static std::size_t index(const ViewIndex& v) { return index(v.s, v.ip, v.jp, v.io, v.jo); }
  /// Inverse of index().
  static ViewIndex unravel(std::size_t flat) {
    ViewIndex v;
    v.jo = static_cast<int>(flat % kViewBins);
    flat /= kViewBins;
    v.io = static_cast<int>(flat % kViewBins);
    flat /= kViewBins;
    v.jp = static_cast<int>(flat % kViewBins);
    flat /= kViewBins;
    v.ip = static_cast<int>(flat % kViewBins);
    v.s = static_cast<int>(flat / kViewBins);
    return v;
  }

  std::uint32_t at(int s, int ip, int jp, int io, int jo) const {
    return votes_[index(s, ip, jp, io, jo)];
  }
  /// All counters, size(), in index() order.
  std::span<const std::uint32_t> votes() const { return votes_; }
  std::span<std::uint32_t> mutable_votes() { return votes_; }
  /// The 1024 counters of position `position` (ViewSpace::position_index()), jo fastest.
  std::span<const std::uint32_t> position_votes(std::size_t position) const {
    return std::span<const std::uint32_t>(votes_).subspan(position * kViewOrientations,
                                                          kViewOrientations);
  }

  void clear() { std::fill(votes_.begin(), votes_.end(), 0u); }

 private:
  int sphere_count_ = 0;
  std::vector<std::uint32_t> votes_;
};

}  // namespace insitu
