// The modeling NBV stage on the real perception of the bundled chair's first scan: it runs in a
// DAG after the perception stages, and its best viewpoint sees what it claims — a simulated
// scan from exactly there (the arm left out) observes at least half of the targets that voted
// for it, judged from the range image alone.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "kernels/view_configs.h"
#include "kernels/view_votes.h"
#include "pipeline/dag.h"
#include "pipeline/perception.h"
#include "pipeline/scheduler.h"
#include "pipeline/sim/sim_executor.h"
#include "pipeline/sim/sim_scanner.h"
#include "schemas/scene.h"
#include "stages/buffer_keys.h"
#include "stages/nbv.h"

namespace insitu {
namespace {

Scene chair() { return load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json"); }

/// Whether the scan from X_WS observes p_W: the pixel nearest p_W's direction (or one of its
/// eight neighbours) has a return at or beyond p_W's distance less `tolerance_m`, or met nothing
/// in range: the ray reached p_W's depth, so p_W is no longer unknown.
bool observed(const RangeImage& image, const ScannerConfig& scanner, const Pose& X_WS,
              const Eigen::Vector3d& p_W, double tolerance_m) {
  const Eigen::Vector3d p_S = X_WS.inverse() * p_W;
  const double distance = p_S.norm();
  if (!(p_S.z() > 0)) return false;
  const Eigen::Vector3d d = p_S / distance;
  // Inverse of contract §5: d = (sin a cos b, sin b, cos a cos b), a = u fov/2, b = v fov/2.
  const double beta = std::asin(d.y());
  const double alpha = std::atan2(d.x(), d.z());
  const double u = alpha / (0.5 * scanner.fov_rad);
  const double v = beta / (0.5 * scanner.fov_rad);
  const int col = static_cast<int>(std::lround(((u + 1.0) * image.width - 1.0) / 2.0));
  const int row = static_cast<int>(std::lround(((v + 1.0) * image.height - 1.0) / 2.0));
  for (int dr = -1; dr <= 1; ++dr) {
    for (int dc = -1; dc <= 1; ++dc) {
      const int r = row + dr;
      const int c = col + dc;
      if (r < 0 || c < 0 || r >= image.height || c >= image.width) continue;
      const float range = image.at(r, c);
      if (range == RangeImage::kNoReturn) continue;
      if (range == RangeImage::kBeyondRange || range >= distance - tolerance_m) return true;
    }
  }
  return false;
}

TEST(NbvStage, ConfigIsValidatedByField) {
  std::string error;
  EXPECT_TRUE(NbvConfig{}.is_valid(&error));
  NbvConfig bad;
  bad.min_fraction = 1.0;
  EXPECT_FALSE(bad.is_valid(&error));
  EXPECT_NE(error.find("min_fraction"), std::string::npos);
  bad = NbvConfig{};
  bad.sphere_radii_m = {0.5, -1.0};
  EXPECT_FALSE(bad.is_valid(&error));
  EXPECT_NE(error.find("sphere_radii_m"), std::string::npos);
  EXPECT_THROW(NbvStage(ScannerConfig{}, Aabb{}, bad, Parallelism{1}), std::invalid_argument);
}

TEST(NbvStage, ChairBestViewpointSeesWhatItClaims) {
  const Scene scene = chair();
  SimExecutor executor(scene, 1);
  Perception perception(scene.scanner, scene.workspace, scene.object_bbox, &scene.robot,
                        Parallelism{2});
  perception.add(executor.scan(0));
  ASSERT_GT(perception.targets().size(), 500u);

  // The NBV stage in a DAG of its own, on the perception's outputs.
  NbvStage nbv(scene.scanner, scene.object_bbox, NbvConfig{}, Parallelism{2});
  BufferStore buffers;
  buffers.emplace(buffer::kTargets) = perception.targets();
  buffers.emplace(buffer::kMap) = perception.map();
  buffers.emplace(buffer::kVisitedViews);
  buffers.emplace(buffer::kViews);
  const std::vector<std::string> inputs =
      buffer_names(buffer::kTargets, buffer::kMap, buffer::kVisitedViews);
  const StageGraph graph({&nbv}, {inputs.begin(), inputs.end()});
  Scheduler(Parallelism{2}).run(graph, buffers);
  const ViewCandidates& views = buffers.get(buffer::kViews);
  ASSERT_FALSE(views.views.empty());
  const Viewpoint& best = views.views.front();
  EXPECT_EQ(best.votes, views.best_votes);
  EXPECT_GT(best.votes, 0.15 * perception.targets().size());
  for (std::size_t i = 1; i < views.views.size(); ++i)
    EXPECT_LE(views.views[i].votes, views.views[i - 1].votes);

  // Which targets voted for it: the kernel, one target at a time.
  const TargetSet& targets = perception.targets();
  ViewVoter voter(Parallelism{2});
  ViewTensor one(nbv.space().sphere_count());
  ViewVoteConfig vote_config = ViewVoteConfig::for_scanner(scene.scanner);
  const Pose X_WS = viewpoint_pose(best.position_W, best.axis_W, 0.0);
  const SimScanner scanner(scene.scanner, executor.world());
  RangeImage image;
  scanner.scan(X_WS, 7, &image);

  // Every k-th target (each vote clears the whole tensor), about 400 of them.
  const std::size_t k = std::max<std::size_t>(1, targets.size() / 400);
  // A control of the judge on the same image: along pixel rays that hit a surface with hits
  // all around, a point 10 cm in front of the hit is observed and one 10 cm behind it is not.
  int in_front = 0, behind = 0, probes = 0;
  for (int row = 8; row < image.height - 8; row += 16) {
    for (int col = 8; col < image.width - 8; col += 16) {
      bool flat = true;
      const float r = image.at(row, col);
      for (int dr = -1; dr <= 1; ++dr)
        for (int dc = -1; dc <= 1; ++dc) {
          const float n = image.at(row + dr, col + dc);
          flat = flat && RangeImage::is_hit(n) && std::abs(n - r) < 0.01f;
        }
      if (!flat || r < 0.3f) continue;
      const Eigen::Vector3d ray_W = X_WS.linear() * pixel_ray_S(scene.scanner, row, col);
      ++probes;
      in_front += observed(image, scene.scanner, X_WS, X_WS.translation() + (r - 0.1) * ray_W, 0.02);
      behind += observed(image, scene.scanner, X_WS, X_WS.translation() + (r + 0.1) * ray_W, 0.02);
    }
  }
  ASSERT_GT(probes, 20);
  EXPECT_EQ(in_front, probes);
  EXPECT_EQ(behind, 0);

  std::size_t voters = 0;
  std::size_t seen = 0;
  for (std::size_t i = 0; i < targets.size(); i += k) {
    voter.vote(1, targets.position_W().col(static_cast<Eigen::Index>(i)).data(),
               targets.normal_W().col(static_cast<Eigen::Index>(i)).data(), perception.map(),
               nbv.space(), vote_config, &one);
    if (one.votes()[best.flat_index] == 0) continue;
    ++voters;
    const Eigen::Vector3d tp = targets.position_W().col(static_cast<Eigen::Index>(i)).cast<double>();
    seen += observed(image, scene.scanner, X_WS, tp, 0.02) ? 1 : 0;
  }
  ASSERT_GT(voters, 20u);
  EXPECT_GE(seen, voters / 2) << seen << " of " << voters << " voters observed";
  std::printf("best viewpoint: %u votes of %zu targets; %zu of %zu sampled voters observed\n",
              best.votes, targets.size(), seen, voters);
}

}  // namespace
}  // namespace insitu

namespace insitu {
namespace {

// The second tier of the 15% rule (PlanningConfig::fallback_min_fraction): reselect() offers,
// from the same votes, the viewpoints that see a smaller share. 100 targets face +x and 10 face
// -z (an underside); a viewpoint below the underside and behind the +x face's plane sees at
// most the 10 of the underside, fewer than 15% of 110.
TEST(NbvStage, ReselectOffersTheViewpointsOfASmallerShare) {
  ScannerConfig scanner;
  const Aabb box{Eigen::Vector3d(-0.1, -0.1, -0.1), Eigen::Vector3d(0.1, 0.1, 0.1)};
  const VoxelGrid map(Aabb{Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1)}, 0.05);
  TargetSet targets(110);
  for (int i = 0; i < 110; ++i) {
    const bool side = i < 100;
    const float a = 0.01f * static_cast<float>(i % 10) - 0.05f;
    const float b = 0.01f * static_cast<float>(i / 10 % 10) - 0.05f;
    targets.mutable_position_W().col(i) = side ? Eigen::Vector3f(0.1f, a, b) : Eigen::Vector3f(a, b * 0.2f, -0.1f);
    targets.mutable_normal_W().col(i) = side ? Eigen::Vector3f(1, 0, 0) : Eigen::Vector3f(0, 0, -1);
  }
  NbvConfig config;
  config.max_candidates = 1u << 22;
  NbvStage nbv(scanner, box, config, Parallelism{1});
  ViewCandidates views;
  nbv.rank(targets, map, {}, &views);
  ASSERT_FALSE(views.views.empty());
  const auto sees_underside = [&](const Viewpoint& v) {
    return v.position_W.z() < -0.2 && v.position_W.x() < 0.1;
  };
  for (const Viewpoint& v : views.views) {
    EXPECT_GT(v.votes, 16u);  // > 15% of 110
    EXPECT_FALSE(sees_underside(v));
  }
  const ViewCandidates first = views;

  nbv.reselect(0.05, config.max_candidates, &views);
  EXPECT_EQ(views.targets, first.targets);
  EXPECT_EQ(views.best_votes, first.best_votes);
  std::size_t underside = 0, above_15 = 0;
  for (std::size_t k = 0; k < views.views.size(); ++k) {
    const Viewpoint& v = views.views[k];
    EXPECT_GT(v.votes, 5u);  // > 5% of 110
    if (k > 0) {
      EXPECT_LE(v.votes, views.views[k - 1].votes);
    }
    EXPECT_EQ(v.votes, nbv.tensor().votes()[v.flat_index]);
    underside += sees_underside(v) ? 1 : 0;
    above_15 += v.votes > 16 ? 1 : 0;
  }
  EXPECT_GT(underside, 0u);
  EXPECT_EQ(above_15, first.views.size());  // the first tier still leads the list

  // At most max_count of them, the best ones.
  const ViewCandidates all = views;
  nbv.reselect(0.05, 3, &views);
  ASSERT_EQ(views.views.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k)
    EXPECT_EQ(views.views[k].flat_index, all.views[k].flat_index);

  nbv.reselect(config.min_fraction, config.max_candidates, &views);
  ASSERT_EQ(views.views.size(), first.views.size());
  for (std::size_t k = 0; k < views.views.size(); ++k)
    EXPECT_EQ(views.views[k].flat_index, first.views[k].flat_index);
}

}  // namespace
}  // namespace insitu
