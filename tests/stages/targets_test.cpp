// TargetStage on simulated scans of an analytic box on a floor.

#include "stages/targets.h"

#include <cstdio>

#include <gtest/gtest.h>

#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "stages/integrate.h"
#include "tests/support/box_on_floor.h"

namespace insitu {
namespace {

namespace bf = box_on_floor;

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return rad_to_deg(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

TEST(TargetsDiagnostic, Print) {
  const bf::Box box;
  const Scene scene = bf::make_scene(box);
  const World world(scene);
  const SimScanner scanner(scene.scanner, world);
  for (double el : {20.0, 45.0, 70.0}) {
    for (double az : {0.0, 30.0}) {
      const Pose X_WS = bf::view(box.center_W, 0.7, az, el);
      RangeImage image;
      scanner.scan(X_WS, 7, &image);
      PointSet model(0, true, true);
      IntegrateStage integrate(scene.scanner, scene.object_bbox);
      integrate.integrate(image, X_WS, model);
      const auto sil = bf::silhouettes(box, X_WS.translation());
      for (NearNormalSource src : {NearNormalSource::kOcclusionSurface, NearNormalSource::kObjectAndOcclusion}) {
        TargetConfig config;
        config.near_normals = src;
        TargetStage stage(scene.scanner, scene.object_bbox, config);
        TargetSet t;
        stage.extract(image, X_WS, 0, model, &t);
        std::vector<double> pos, ang_occ, ang_hid;
        std::size_t far = 0, far_corner = 0;
        for (std::size_t i = 0; i < t.size(); ++i) {
          const Eigen::Vector3d p = t.position_W().col(i).cast<double>();
          if (t.kind()[i] == TargetKind::kFar) { ++far; continue; }
          double best = 1e9; const bf::Silhouette* bs = nullptr;
          for (const auto& s : sil) {
            if (bf::distance_to_segment(p, s.edge.a_W, s.edge.b_W) > 0.03) continue;
            const double d = std::abs(s.occlusion_normal_W.dot(p - s.edge.a_W));
            if (d < best) { best = d; bs = &s; }
          }
          pos.push_back(best);
          if (!bs || best > 0.004) {
            if (src == NearNormalSource::kOcclusionSurface)
              std::printf("     odd target %.3f %.3f %.3f  dist_box %.4f best %.4f n %.2f %.2f %.2f\n", p.x(), p.y(), p.z(),
                          bf::distance_to_box(box, p), best, t.normal_W()(0, i), t.normal_W()(1, i), t.normal_W()(2, i));
            continue;
          }
          // skip near corners of the edge
          const double ta = (p - bs->edge.a_W).norm(), tb = (p - bs->edge.b_W).norm();
          if (std::min(ta, tb) < 0.05) { ++far_corner; continue; }
          ang_occ.push_back(angle_deg(t.normal_W().col(i).cast<double>(), bs->occlusion_normal_W));
          ang_hid.push_back(angle_deg(t.normal_W().col(i).cast<double>(), bs->hidden_normal_W));
        }
        auto stats = [](std::vector<double> v) {
          if (v.empty()) return std::string("-");
          std::sort(v.begin(), v.end());
          char b[128];
          std::snprintf(b, sizeof b, "med %.2f p90 %.2f p99 %.2f max %.2f (n %zu)", v[v.size() / 2], v[v.size() * 9 / 10], v[v.size() * 99 / 100], v.back(), v.size());
          return std::string(b);
        };
        std::printf("el %g az %g src %d: lines %zu samples %zu inbox %zu targets %zu far %zu model %zu sil %zu\n", el, az, (int)src,
                    stage.last_stats().lines, stage.last_stats().samples, stage.last_stats().in_bbox, t.size(), far, model.size(), sil.size());
        std::printf("   pos_mm: %s\n", stats([&] { auto v = pos; for (auto& x : v) x *= 1000; return v; }()).c_str());
        std::printf("   ang_occ: %s\n   ang_hid: %s\n", stats(ang_occ).c_str(), stats(ang_hid).c_str());
      }
    }
  }
}

}  // namespace
}  // namespace insitu

namespace insitu {
namespace {
TEST(TargetsDiagnostic, Empties) {
  const bf::Box box;
  const Scene scene = bf::make_scene(box);
  const World world(scene);
  const SimScanner scanner(scene.scanner, world);
  std::vector<std::pair<double, double>> views;
  for (int k = 0; k < 4; ++k) views.push_back({45.0 + 90.0 * k, 35.0});
  for (int k = 0; k < 4; ++k) views.push_back({90.0 * k, 55.0});
  views.push_back({0.0, 85.0});
  for (int k = 0; k < 4; ++k) views.push_back({22.5 + 90.0 * k, 25.0});
  PointSet model(0, true, true);
  IntegrateStage integrate(scene.scanner, scene.object_bbox);
  TargetStage stage(scene.scanner, scene.object_bbox);
  int index = 0;
  for (auto [az, el] : views) {
    const Pose X_WS = bf::view(box.center_W, 0.7, az, el);
    RangeImage image;
    scanner.scan(X_WS, 100 + index, &image);
    integrate.integrate(image, X_WS, model);
    stage.update(image, X_WS, index, model);
    const auto& s = stage.last_stats();
    std::printf("view %d az %g el %g: lines %zu inbox %zu seen_before %zu merged %zu added %zu retired %zu total %zu (model %zu)\n",
                index, az, el, s.lines, s.in_bbox, s.seen_before, s.merged, s.added, s.retired, s.total, model.size());
    ++index;
  }
  const TargetSet& t = stage.targets();
  for (std::size_t i = 0; i < t.size(); ++i) {
    const Eigen::Vector3d p = t.position_W().col(i).cast<double>();
    std::printf("  left %.3f %.3f %.3f scan %d kind %d dbox %.4f n %.2f %.2f %.2f w %.0f\n", p.x(), p.y(), p.z(), t.scan_index()[i], (int)t.kind()[i],
                bf::distance_to_box(box, p), t.normal_W()(0, i), t.normal_W()(1, i), t.normal_W()(2, i), t.weight()[i]);
  }
}
}  // namespace
}  // namespace insitu

namespace insitu {
namespace {
void run_views(const std::vector<std::pair<double, double>>& views, const char* label) {
  const bf::Box box;
  const Scene scene = bf::make_scene(box);
  const World world(scene);
  const SimScanner scanner(scene.scanner, world);
  PointSet model(0, true, true);
  IntegrateStage integrate(scene.scanner, scene.object_bbox);
  TargetStage stage(scene.scanner, scene.object_bbox);
  int index = 0;
  std::printf("%s\n", label);
  for (auto [az, el] : views) {
    const Pose X_WS = bf::view(box.center_W, 0.7, az, el);
    RangeImage image;
    scanner.scan(X_WS, 100 + index, &image);
    integrate.integrate(image, X_WS, model);
    stage.update(image, X_WS, index, model);
    const auto& s = stage.last_stats();
    std::printf("view %d az %g el %g: lines %zu inbox %zu seen_before %zu merged %zu added %zu retired %zu total %zu (model %zu)\n",
                index, az, el, s.lines, s.in_bbox, s.seen_before, s.merged, s.added, s.retired, s.total, model.size());
    ++index;
  }
  const TargetSet& t = stage.targets();
  int near_back = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const Eigen::Vector3d p = t.position_W().col(i).cast<double>();
    if (std::abs(p.x() - (box.center_W.x() - box.half_m.x())) < 0.03) ++near_back;
  }
  std::printf("  remaining %zu, within 3 cm of the x- face plane %d\n", t.size(), near_back);
}
TEST(TargetsDiagnostic, OneSided) {
  run_views({{0, 35}, {0, 35}, {0, 35}}, "same view x3");
  run_views({{-30, 35}, {0, 55}, {30, 35}, {0, 20}, {60, 45}, {-60, 45}, {0, 85}}, "front half only");
}
}  // namespace
}  // namespace insitu

#include "stages/map_update.h"
namespace insitu {
namespace {
TEST(TargetsDiagnostic, VoxelStates) {
  const bf::Box box;
  const Scene scene = bf::make_scene(box);
  const World world(scene);
  const SimScanner scanner(scene.scanner, world);
  RobotConfig robot; robot_preset("ur5e", &robot);
  for (double res : {0.02, 0.01, 0.005}) {
    VoxelGrid map(scene.workspace.box, res);
    MapUpdateStage mu(scene.scanner, robot);
    PointSet model(0, true, true);
    IntegrateStage integrate(scene.scanner, scene.object_bbox);
    TargetStage stage(scene.scanner, scene.object_bbox);
    const Pose X_WS = bf::view(box.center_W, 0.7, 45, 35);
    Scan scan;
    scanner.scan(X_WS, 1, &scan.image);
    scan.X_WS = X_WS;
    mu.update(scan, {}, map);
    integrate.integrate(scan.image, X_WS, model);
    stage.update(scan.image, X_WS, 0, model);
    int counts[3] = {0, 0, 0};
    for (std::size_t i = 0; i < stage.targets().size(); ++i)
      counts[map.state_at(stage.targets().position_W().col(i).cast<double>())]++;
    std::printf("res %.3f: targets %zu unknown %d free %d occupied %d\n", res, stage.targets().size(), counts[0], counts[1], counts[2]);
  }
}
}  // namespace
}  // namespace insitu
