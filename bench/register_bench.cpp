// Registration and normals against PCL, on the same data in the same run.
//
//  - ICP: two full 256x256 analytic scans (~65k points each, 1 mm range noise, normals by PCA
//    at 2 cm) of a chair on a floor, 30 degrees apart; the source's reported scanner pose is off
//    by 2 cm and 3 degrees (scanner frame, ~6 cm at the object). insitu's
//    PointToPlaneRegistration vs pcl::IterativeClosestPointWithNormals; counters error_mm and
//    error_deg are the residual error of the recovered correction against the truth (at the
//    source centroid). Both are timed from the clouds with normals to the pose, target kd-tree
//    build included.
//  - Normals: PCA normals at 2 cm on 48k points of one scan, kd-tree build included: insitu's
//    KdTree + pca_normals vs pcl::NormalEstimationOMP (both threads).

#include <cstdio>
#include <random>

#include <benchmark/benchmark.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include "kernels/kdtree.h"
#include "kernels/normals.h"
#include "stages/register.h"
#include "tests/support/analytic_scans.h"

namespace insitu {
namespace {

constexpr double kNormalRadiusM = 0.02;

struct Pair {
  Eigen::Matrix3Xf target_xyz, target_normals;
  Eigen::Matrix3Xf source_xyz, source_normals;  // in W through the reported pose
  Eigen::Vector3d source_viewpoint_W;
  Pose X_true;                                   // the correction to find
  Eigen::Vector3d source_centroid_W;
};

Eigen::Matrix3Xf normals_of(const Eigen::Matrix3Xf& p, const Eigen::Vector3d& eye) {
  KdTree tree;
  tree.build(static_cast<std::size_t>(p.cols()), p.data());
  Eigen::Matrix3Xf n(3, p.cols());
  std::vector<std::uint8_t> ok(static_cast<std::size_t>(p.cols()));
  pca_normals(tree, static_cast<std::size_t>(p.cols()), p.data(), static_cast<float>(kNormalRadiusM),
              5, eye.cast<float>(), n.data(), ok.data());
  return n;
}

Pose view_from(double azimuth_deg, double elevation_deg, double distance_m) {
  const Eigen::Vector3d target(0, 0, 0.4);
  const double az = deg_to_rad(azimuth_deg), el = deg_to_rad(elevation_deg);
  return analytic::look_at(target + distance_m * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                                 std::cos(el) * std::sin(az),
                                                                 std::sin(el)),
                           target);
}

const Pair& pair() {
  static const Pair p = [] {
    std::mt19937_64 rng(77);
    const analytic::Object obj = analytic::chair_object(/*with_floor=*/true);
    const Pose A = view_from(0.0, 40.0, 0.9);
    const Pose B = view_from(30.0, 40.0, 0.9);
    const double fov = deg_to_rad(45.0);
    const analytic::Scan a = analytic::scan(obj, A, 256, 256, fov, 0.001, rng);
    const analytic::Scan b = analytic::scan(obj, B, 256, 256, fov, 0.001, rng);
    const Pose B_reported = analytic::perturbed_pose(B, 0.02, deg_to_rad(3.0), rng);
    Pair out;
    out.target_xyz = a.p_W;
    out.target_normals = normals_of(a.p_W, A.translation());
    const Pose X_rep = B_reported * B.inverse();
    out.source_xyz = (X_rep.linear().cast<float>() * b.p_W).colwise() + X_rep.translation().cast<float>();
    out.source_viewpoint_W = B_reported.translation();
    out.source_normals = normals_of(out.source_xyz, out.source_viewpoint_W);
    out.X_true = X_rep.inverse();
    out.source_centroid_W = out.source_xyz.cast<double>().rowwise().mean();
    const analytic::PoseError e0 = analytic::pose_error(Pose::Identity(), out.X_true, out.source_centroid_W);
    std::fprintf(stderr, "pair: target %ld points, source %ld points, initial error %.1f mm %.2f deg\n",
                 static_cast<long>(a.p_W.cols()), static_cast<long>(b.p_W.cols()),
                 e0.translation_m * 1e3, rad_to_deg(e0.rotation_rad));
    return out;
  }();
  return p;
}

void set_error_counters(benchmark::State& state, const Pose& X) {
  const analytic::PoseError e = analytic::pose_error(X, pair().X_true, pair().source_centroid_W);
  state.counters["error_mm"] = e.translation_m * 1e3;
  state.counters["error_deg"] = rad_to_deg(e.rotation_rad);
}

void BM_InsituIcp(benchmark::State& state, bool given_source_normals) {
  const Pair& p = pair();
  PointToPlaneRegistration reg;
  RegisterResult r;
  for (auto _ : state) {
    reg.set_target(p.target_xyz, p.target_normals);
    r = reg.align(p.source_xyz, given_source_normals ? &p.source_normals : nullptr, p.source_viewpoint_W);
    benchmark::DoNotOptimize(r);
  }
  if (r.status != RegisterStatus::kConverged) state.SkipWithError(to_string(r.status));
  set_error_counters(state, r.X_correction_W);
  state.counters["inliers"] = static_cast<double>(r.inliers);
  state.counters["iterations"] = r.iterations;
  state.counters["ceres_iterations"] = r.ceres_iterations;
}
BENCHMARK_CAPTURE(BM_InsituIcp, given_normals, true)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(BM_InsituIcp, own_source_normals, false)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime()->MinTime(2.0);

pcl::PointCloud<pcl::PointNormal>::Ptr to_pcl(const Eigen::Matrix3Xf& xyz, const Eigen::Matrix3Xf& n) {
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud(new pcl::PointCloud<pcl::PointNormal>);
  cloud->resize(static_cast<std::size_t>(xyz.cols()));
  for (Eigen::Index i = 0; i < xyz.cols(); ++i) {
    pcl::PointNormal& q = (*cloud)[static_cast<std::size_t>(i)];
    q.x = xyz(0, i); q.y = xyz(1, i); q.z = xyz(2, i);
    q.normal_x = n(0, i); q.normal_y = n(1, i); q.normal_z = n(2, i);
  }
  return cloud;
}

// PCL's point-to-plane ICP with a fixed correspondence distance (it has no shrinking gate):
// `coarse_m` must cover the initial error; with fine_m > 0 a second run from the first one's
// result uses fine_m (coarse-to-fine, as insitu's gate does).
void BM_PclIcpWithNormals(benchmark::State& state, double coarse_m, double fine_m) {
  const Pair& p = pair();
  const auto source = to_pcl(p.source_xyz, p.source_normals);
  const auto target = to_pcl(p.target_xyz, p.target_normals);
  Eigen::Matrix4f T = Eigen::Matrix4f::Identity();
  bool converged = false;
  for (auto _ : state) {
    pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
    icp.setInputSource(source);
    icp.setInputTarget(target);
    icp.setMaxCorrespondenceDistance(coarse_m);
    icp.setMaximumIterations(50);
    icp.setTransformationEpsilon(1e-10);
    icp.setEuclideanFitnessEpsilon(1e-12);
    pcl::PointCloud<pcl::PointNormal> aligned;
    icp.align(aligned);
    T = icp.getFinalTransformation();
    converged = icp.hasConverged();
    if (fine_m > 0) {
      icp.setMaxCorrespondenceDistance(fine_m);
      icp.align(aligned, T);
      T = icp.getFinalTransformation();
      converged = converged && icp.hasConverged();
    }
    benchmark::DoNotOptimize(T);
  }
  if (!converged) state.SkipWithError("PCL ICP did not converge");
  Pose X = Pose::Identity();
  X.matrix() = T.cast<double>();
  set_error_counters(state, X);
}
BENCHMARK_CAPTURE(BM_PclIcpWithNormals, gate_10cm, 0.10, 0.0)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime()->Iterations(3);
BENCHMARK_CAPTURE(BM_PclIcpWithNormals, gate_10cm_then_8mm, 0.10, 0.008)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime()->Iterations(3);

// ---- Normals: 48k points at 2 cm.

const Eigen::Matrix3Xf& normals_cloud() {
  static const Eigen::Matrix3Xf c = pair().target_xyz.leftCols(std::min<Eigen::Index>(48000, pair().target_xyz.cols()));
  return c;
}
const Eigen::Vector3d kViewpointA = view_from(0.0, 40.0, 0.9).translation();

Eigen::Matrix3Xf g_insitu_normals;

void BM_InsituNormals(benchmark::State& state) {
  const Eigen::Matrix3Xf& c = normals_cloud();
  const auto n = static_cast<std::size_t>(c.cols());
  KdTree tree;
  Eigen::Matrix3Xf normals(3, c.cols());
  std::vector<std::uint8_t> ok(n);
  for (auto _ : state) {
    tree.build(n, c.data());
    pca_normals(tree, n, c.data(), static_cast<float>(kNormalRadiusM), 5, kViewpointA.cast<float>(),
                normals.data(), ok.data());
    benchmark::DoNotOptimize(normals.data());
  }
  g_insitu_normals = normals;
  state.counters["points"] = static_cast<double>(n);
  double neighbours = 0;
  for (std::size_t i = 0; i < n; i += 97)
    neighbours += static_cast<double>(tree.radius_search(c.data() + 3 * i, kNormalRadiusM, 0, nullptr, nullptr));
  state.counters["mean_neighbours"] = neighbours / static_cast<double>((n + 96) / 97);
}
BENCHMARK(BM_InsituNormals)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime()->MinTime(2.0);

void BM_PclNormalEstimationOMP(benchmark::State& state) {
  const Eigen::Matrix3Xf& c = normals_cloud();
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(static_cast<std::size_t>(c.cols()));
  for (Eigen::Index i = 0; i < c.cols(); ++i)
    (*cloud)[static_cast<std::size_t>(i)] = pcl::PointXYZ(c(0, i), c(1, i), c(2, i));
  pcl::PointCloud<pcl::Normal> normals;
  for (auto _ : state) {
    pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> ne(2);
    ne.setInputCloud(cloud);
    ne.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
    ne.setRadiusSearch(kNormalRadiusM);
    ne.setViewPoint(static_cast<float>(kViewpointA.x()), static_cast<float>(kViewpointA.y()),
                    static_cast<float>(kViewpointA.z()));
    ne.compute(normals);
    benchmark::DoNotOptimize(normals.data());
  }
  // Agreement with insitu's normals (same points, same radius): mean angle.
  if (g_insitu_normals.cols() == c.cols()) {
    double sum_deg = 0;
    std::size_t count = 0;
    for (Eigen::Index i = 0; i < c.cols(); ++i) {
      const pcl::Normal& q = normals[static_cast<std::size_t>(i)];
      const Eigen::Vector3f a(q.normal_x, q.normal_y, q.normal_z);
      if (!a.allFinite() || g_insitu_normals.col(i).squaredNorm() == 0) continue;
      sum_deg += rad_to_deg(std::acos(std::clamp<double>(a.dot(g_insitu_normals.col(i)), -1.0, 1.0)));
      ++count;
    }
    state.counters["mean_angle_to_insitu_deg"] = count ? sum_deg / static_cast<double>(count) : -1;
  }
}
BENCHMARK(BM_PclNormalEstimationOMP)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime()->MinTime(2.0);

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
