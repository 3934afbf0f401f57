#pragma once
/// @file
/// TargetSet: the target patches of the paper (Torabi & Gupta 2012, sections 3.3-3.4): points of
/// the unknown region bordering the seen part of the object surface, each with the normal of the
/// small surface patch expected there. Its size is the termination criterion of section 5: the
/// model is complete (within the resolution) when the set is empty.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace insitu {

/// Where a target comes from: either end of an occlusion line (paper, Fig. 2), or the open
/// boundary of the integrated model (stages/targets.h, step 6).
enum class TargetKind : std::uint8_t {
  /// Beside p_near, the seen point in front of the range discontinuity (or beside a hit whose
  /// neighbour had no return, lay beyond range or outside the image). Its patch is estimated
  /// from the occlusion surface, where the occluded surface starts.
  kNear = 0,
  /// Beside p_far, the seen point behind the discontinuity: its patch continues the far surface
  /// into the shadow of the near one.
  kFar = 1,
  /// Beyond a point where the model's seen surface ends without a range jump of the scan that
  /// made it (it continues past the breakdown angle, or into space no scan covered): on the
  /// continuation of the seen surface, with the seen surface's normal.
  kBoundary = 2,
};

/// Target patches as a structure of arrays. Every column has size() entries; resize() resizes
/// them all together, and references or pointers into a column go stale on resize().
///  - position_W: 3 x N float, metres, world frame W: the target point tp_i, on an occlusion line
///    within d_res of the seen surface (or just beyond the model's open boundary);
///  - normal_W: 3 x N float, unit vectors, world frame: the estimated patch normal n_i, oriented
///    to the side the patch can be seen from (its observation cone is the set of directions
///    within the breakdown angle of it);
///  - kind: N TargetKind (near or far end of its occlusion line, or the model's boundary);
///  - scan_index: N int32, the index (Scan::index) of the scan that created the target;
///  - weight: N float >= 1, how many samples (of this and later scans) were merged into it;
///  - pca_normal: N uint8, 1 if the normal is a PCA fit of the target's neighbourhood, 0 if the
///    neighbourhood was too sparse and the normal was derived from its occlusion line alone;
///  - attempts: N uint8, how many modeling scans were aimed so that the target lay in their field
///    of view, in range and facing them, and left it in place (it was hidden after all, or lies
///    where no scan can see, e.g. along a contact). The loop stops voting for a target after a
///    few attempts (pipeline/planning.h).
class TargetSet {
 public:
  TargetSet() = default;
  explicit TargetSet(std::size_t n) { resize(n); }

  std::size_t size() const { return kind_.size(); }
  bool empty() const { return kind_.empty(); }

  void resize(std::size_t n) {
    position_W_.conservativeResize(3, static_cast<Eigen::Index>(n));
    normal_W_.conservativeResize(3, static_cast<Eigen::Index>(n));
    kind_.resize(n, TargetKind::kNear);
    scan_index_.resize(n, 0);
    weight_.resize(n, 1.0f);
    pca_normal_.resize(n, 0);
    attempts_.resize(n, 0);
  }
  void clear() { resize(0); }

  const Eigen::Matrix3Xf& position_W() const { return position_W_; }
  Eigen::Matrix3Xf& mutable_position_W() { return position_W_; }
  const Eigen::Matrix3Xf& normal_W() const { return normal_W_; }
  Eigen::Matrix3Xf& mutable_normal_W() { return normal_W_; }
  const std::vector<TargetKind>& kind() const { return kind_; }
  std::vector<TargetKind>& mutable_kind() { return kind_; }
  const std::vector<std::int32_t>& scan_index() const { return scan_index_; }
  std::vector<std::int32_t>& mutable_scan_index() { return scan_index_; }
  const std::vector<float>& weight() const { return weight_; }
  std::vector<float>& mutable_weight() { return weight_; }
  const std::vector<std::uint8_t>& pca_normal() const { return pca_normal_; }
  std::vector<std::uint8_t>& mutable_pca_normal() { return pca_normal_; }
  const std::vector<std::uint8_t>& attempts() const { return attempts_; }
  std::vector<std::uint8_t>& mutable_attempts() { return attempts_; }

  /// Number of targets of `kind`.
  std::size_t count(TargetKind kind) const {
    std::size_t n = 0;
    for (TargetKind k : kind_) n += k == kind ? 1 : 0;
    return n;
  }

  /// Appends target i of `other` (other may not be *this).
  void push_back_from(const TargetSet& other, std::size_t i) {
    const std::size_t n = size();
    resize(n + 1);
    copy_target(other, i, n);
  }

  /// The targets at `indices` (each < size()), in their order in this set.
  TargetSet subset(const std::vector<std::uint32_t>& indices) const {
    std::vector<std::uint8_t> keep(size(), 0);
    for (const std::uint32_t i : indices) keep[i] = 1;
    TargetSet out = *this;
    out.keep_if(keep);
    return out;
  }

  /// Keeps the targets whose keep[i] != 0 (keep has size() entries), in their order.
  void keep_if(const std::vector<std::uint8_t>& keep) {
    std::size_t out = 0;
    for (std::size_t i = 0; i < size(); ++i) {
      if (!keep[i]) continue;
      if (out != i) copy_target(*this, i, out);
      ++out;
    }
    resize(out);
  }

 private:
  void copy_target(const TargetSet& from, std::size_t i, std::size_t to) {
    const auto src = static_cast<Eigen::Index>(i);
    const auto dst = static_cast<Eigen::Index>(to);
    position_W_.col(dst) = from.position_W_.col(src);
    normal_W_.col(dst) = from.normal_W_.col(src);
    kind_[to] = from.kind_[i];
    scan_index_[to] = from.scan_index_[i];
    weight_[to] = from.weight_[i];
    pca_normal_[to] = from.pca_normal_[i];
    attempts_[to] = from.attempts_[i];
  }

  Eigen::Matrix3Xf position_W_;
  Eigen::Matrix3Xf normal_W_;
  std::vector<TargetKind> kind_;
  std::vector<std::int32_t> scan_index_;
  std::vector<float> weight_;
  std::vector<std::uint8_t> pca_normal_;
  std::vector<std::uint8_t> attempts_;
};

}  // namespace insitu
