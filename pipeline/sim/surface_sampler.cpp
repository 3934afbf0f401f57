#include "pipeline/sim/surface_sampler.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <utility>

#include <Eigen/Geometry>


namespace insitu {
namespace {

// One piece of surface that can be sampled uniformly: a parallelogram o + s u + t v, a
// triangle o + s u + t v (s + t <= 1), a sphere, a cylinder's side, or a disk (a cap).
struct Patch {
  enum class Type { kParallelogram, kTriangle, kSphere, kCylinderSide, kDisk };
  Type type = Type::kTriangle;
  int object = -1;
  bool two_sided = false;  // meshes: see the header
  Eigen::Vector3d o = Eigen::Vector3d::Zero();
  Eigen::Vector3d u = Eigen::Vector3d::Zero();  // edge; cylinder, disk: first radial axis
  Eigen::Vector3d v = Eigen::Vector3d::Zero();  // edge; cylinder, disk: second radial axis
  Eigen::Vector3d n = Eigen::Vector3d::Zero();  // outward normal; cylinder: its axis
  double radius_m = 0.0;
  double half_height_m = 0.0;
  double area_m2 = 0.0;
};

// Uniform in [0, 1) from the top 53 bits: the same numbers on every standard library
// (std::uniform_real_distribution is implementation-defined).
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

void add_patches(const Shape& shape, int object, std::vector<Patch>* patches) {
  const Pose& X = shape.X_WO;
  const Eigen::Matrix3d& R = X.linear();
  switch (shape.kind) {
    case Shape::Kind::kBox: {
      const Eigen::Vector3d h = 0.5 * shape.box_size_m;
      for (int axis = 0; axis < 3; ++axis) {
        const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
        for (double side : {-1.0, 1.0}) {
          Patch p;
          p.type = Patch::Type::kParallelogram;
          p.object = object;
          Eigen::Vector3d corner = -h;
          corner[axis] = side * h[axis];
          p.o = X * corner;
          p.u = R.col(a1) * shape.box_size_m[a1];
          p.v = R.col(a2) * shape.box_size_m[a2];
          p.n = R.col(axis) * side;
          p.area_m2 = shape.box_size_m[a1] * shape.box_size_m[a2];
          patches->push_back(p);
        }
      }
      break;
    }
    case Shape::Kind::kSphere: {
      Patch p;
      p.type = Patch::Type::kSphere;
      p.object = object;
      p.o = X.translation();
      p.radius_m = shape.radius_m;
      p.area_m2 = 4.0 * kPi * shape.radius_m * shape.radius_m;
      patches->push_back(p);
      break;
    }
    case Shape::Kind::kCylinder: {
      Patch side;
      side.type = Patch::Type::kCylinderSide;
      side.object = object;
      side.o = X.translation();
      side.u = R.col(0);
      side.v = R.col(1);
      side.n = R.col(2);
      side.radius_m = shape.radius_m;
      side.half_height_m = 0.5 * shape.height_m;
      side.area_m2 = 2.0 * kPi * shape.radius_m * shape.height_m;
      patches->push_back(side);
      for (double s : {-1.0, 1.0}) {
        Patch cap;
        cap.type = Patch::Type::kDisk;
        cap.object = object;
        cap.o = X.translation() + s * side.half_height_m * R.col(2);
        cap.u = R.col(0);
        cap.v = R.col(1);
        cap.n = s * R.col(2);
        cap.radius_m = shape.radius_m;
        cap.area_m2 = kPi * shape.radius_m * shape.radius_m;
        patches->push_back(cap);
      }
      break;
    }
    case Shape::Kind::kMesh: {
      const TriangleMesh& mesh = shape.mesh_triangles();
      for (int t = 0; t < mesh.num_triangles(); ++t) {
        const Eigen::Vector3d a = X * mesh.vertices.col(mesh.triangles(0, t)).cast<double>();
        const Eigen::Vector3d b = X * mesh.vertices.col(mesh.triangles(1, t)).cast<double>();
        const Eigen::Vector3d c = X * mesh.vertices.col(mesh.triangles(2, t)).cast<double>();
        const Eigen::Vector3d cross = (b - a).cross(c - a);
        const double twice_area = cross.norm();
        if (!(twice_area > 0.0)) continue;  // degenerate: no area, never sampled
        Patch p;
        p.type = Patch::Type::kTriangle;
        p.object = object;
        p.two_sided = true;
        p.o = a;
        p.u = b - a;
        p.v = c - a;
        p.n = cross / twice_area;
        p.area_m2 = 0.5 * twice_area;
        patches->push_back(p);
      }
      break;
    }
  }
}

std::vector<Patch> patches_of(const Scene& scene) {
  std::vector<Patch> patches;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) add_patches(scene.objects[i], static_cast<int>(i), &patches);
  return patches;
}

// A uniform point of the patch and its outward normal.
void sample_patch(const Patch& p, std::mt19937_64& rng, Eigen::Vector3d* x, Eigen::Vector3d* n) {
  switch (p.type) {
    case Patch::Type::kParallelogram: {
      const double s = uniform01(rng), t = uniform01(rng);
      *x = p.o + s * p.u + t * p.v;
      *n = p.n;
      return;
    }
    case Patch::Type::kTriangle: {
      double s = uniform01(rng), t = uniform01(rng);
      if (s + t > 1.0) { s = 1.0 - s; t = 1.0 - t; }  // fold the other half of the parallelogram
      *x = p.o + s * p.u + t * p.v;
      *n = p.n;
      return;
    }
    case Patch::Type::kSphere: {
      // Archimedes: z uniform in [-1, 1] and the azimuth uniform is uniform by area.
      const double z = 2.0 * uniform01(rng) - 1.0, phi = 2.0 * kPi * uniform01(rng);
      const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
      *n = Eigen::Vector3d(rho * std::cos(phi), rho * std::sin(phi), z);
      *x = p.o + p.radius_m * *n;
      return;
    }
    case Patch::Type::kCylinderSide: {
      const double phi = 2.0 * kPi * uniform01(rng), h = (2.0 * uniform01(rng) - 1.0) * p.half_height_m;
      *n = std::cos(phi) * p.u + std::sin(phi) * p.v;
      *x = p.o + p.radius_m * *n + h * p.n;
      return;
    }
    case Patch::Type::kDisk: {
      const double r = p.radius_m * std::sqrt(uniform01(rng)), phi = 2.0 * kPi * uniform01(rng);
      *x = p.o + r * (std::cos(phi) * p.u + std::sin(phi) * p.v);
      *n = p.n;
      return;
    }
  }
}

// Any unit vector orthogonal to unit n, then the rotation taking +z to n.
Eigen::Matrix3d frame_of(const Eigen::Vector3d& n) {
  const Eigen::Vector3d helper = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d t1 = n.cross(helper).normalized();
  Eigen::Matrix3d F;
  F.col(0) = t1;
  F.col(1) = n.cross(t1);
  F.col(2) = n;
  return F;
}

// Is o inside a solid of the world? Walks the ray from o along d through every surface it
// crosses: o is inside shape S if the first surface of S met is met from S's inside (exact for
// closed, consistently wound shapes). Surfaces coincident along the ray (glued faces crossed
// square on) are crossed together, so one of them may go unseen; the escape test catches
// glued faces anyway.
bool inside_a_solid(const World& world, Eigen::Vector3d o, const Eigen::Vector3d& d) {
  constexpr int kMaxCrossings = 64;
  constexpr double kStepM = 1e-7;  // past the crossing; far above the double refinement's error
  constexpr double kUnbounded = std::numeric_limits<double>::infinity();
  std::vector<std::pair<ShapeSet, int>> met;
  Hit hit;
  for (int k = 0; k < kMaxCrossings && world.cast(o, d, kUnbounded, &hit); ++k) {
    const std::pair<ShapeSet, int> shape{hit.set, hit.shape_index};
    if (std::find(met.begin(), met.end(), shape) == met.end()) {
      if (!hit.front_face) return true;
      met.push_back(shape);
    }
    o = hit.p_W + kStepM * d;
  }
  return false;
}

// (b) of the header for one side of the surface: some escape ray free for the escape
// distance, and the start point not inside another solid (a solid larger than the escape
// distance would otherwise let rays run free inside it).
bool escapes(const World& world, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
             const std::vector<Eigen::Vector3d>& dirs_local, const SurfaceSamplingConfig& config) {
  const Eigen::Matrix3d F = frame_of(n);
  const Eigen::Vector3d origin = p + config.surface_offset_m * n;
  Hit hit;
  bool free = false;
  for (const Eigen::Vector3d& d : dirs_local) {
    if (!world.cast(origin, F * d, config.escape_distance_m, &hit)) { free = true; break; }
  }
  return free && !inside_a_solid(world, origin, n);
}

}  // namespace

bool SurfaceSamplingConfig::is_valid(std::string* error) const {
  auto fail = [error](const char* key, const char* what) {
    if (error != nullptr) *error = std::string(key) + ": " + what;
    return false;
  };
  if (!(samples_per_m2 > 0.0 && std::isfinite(samples_per_m2))) return fail("samples_per_m2", "must be > 0");
  if (max_samples < 1) return fail("max_samples", "must be >= 1");
  if (!(escape_distance_m > 0.0)) return fail("escape_distance_m", "must be > 0");
  if (escape_directions < 1) return fail("escape_directions", "must be >= 1");
  if (!(surface_offset_m > 0.0 && surface_offset_m < escape_distance_m))
    return fail("surface_offset_m", "must be > 0 and below escape_distance_m");
  return true;
}

std::vector<Eigen::Vector3d> escape_directions(double breakdown_angle_rad, int count) {
  std::vector<Eigen::Vector3d> dirs;
  dirs.reserve(static_cast<std::size_t>(count));
  dirs.emplace_back(0.0, 0.0, 1.0);
  // The other count - 1 at equal solid angles: cos(theta) uniform over [cos(angle), 1],
  // azimuths advancing by the golden angle.
  const double cos_max = std::cos(breakdown_angle_rad);
  const double golden_rad = kPi * (3.0 - std::sqrt(5.0));
  const int m = count - 1;
  for (int i = 0; i < m; ++i) {
    const double z = 1.0 - (1.0 - cos_max) * (i + 0.5) / m;
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden_rad * i;
    dirs.emplace_back(rho * std::cos(phi), rho * std::sin(phi), z);
  }
  return dirs;
}

double object_surface_area_m2(const Scene& scene) {
  double area = 0.0;
  for (const Patch& p : patches_of(scene)) area += p.area_m2;
  return area;
}

SurfaceSamples sample_object_surfaces(const Scene& scene, const World& world,
                                      const SurfaceSamplingConfig& config, Parallelism parallelism) {
  std::string error;
  if (!config.is_valid(&error)) throw std::invalid_argument("SurfaceSamplingConfig: " + error);
  const std::vector<Patch> patches = patches_of(scene);
  std::vector<double> cumulative(patches.size());
  double area = 0.0;
  for (std::size_t i = 0; i < patches.size(); ++i) cumulative[i] = (area += patches[i].area_m2);

  SurfaceSamples out;
  out.area_m2 = area;
  const auto n = static_cast<std::size_t>(
      std::min<double>(std::llround(area * config.samples_per_m2), static_cast<double>(config.max_samples)));
  if (patches.empty() || n == 0) return out;
  out.p_W.resize(3, static_cast<Eigen::Index>(n));
  out.normal_W.resize(3, static_cast<Eigen::Index>(n));
  out.object_index.resize(n);
  out.observable.assign(n, 0);
  std::vector<std::uint8_t> two_sided(n, 0);

  // Serial: one generator, so the samples do not depend on the thread count.
  std::mt19937_64 rng(config.seed);
  for (std::size_t i = 0; i < n; ++i) {
    const double pick = uniform01(rng) * area;
    const std::size_t k = std::min<std::size_t>(
        static_cast<std::size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin()),
        patches.size() - 1);
    Eigen::Vector3d x = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitZ();
    sample_patch(patches[k], rng, &x, &normal);
    out.p_W.col(static_cast<Eigen::Index>(i)) = x;
    out.normal_W.col(static_cast<Eigen::Index>(i)) = normal;
    out.object_index[i] = patches[k].object;
    two_sided[i] = patches[k].two_sided ? 1 : 0;
  }

  const std::vector<Eigen::Vector3d> dirs =
      escape_directions(scene.scanner.breakdown_angle_rad, config.escape_directions);
  parallel_for(n, parallelism, [&](std::size_t i) {
    const Eigen::Vector3d p = out.p_W.col(static_cast<Eigen::Index>(i));
    if (!scene.object_bbox.contains(p)) return;
    const Eigen::Vector3d normal = out.normal_W.col(static_cast<Eigen::Index>(i));
    const bool seen = escapes(world, p, normal, dirs, config) ||
                      (two_sided[i] && escapes(world, p, -normal, dirs, config));
    out.observable[i] = seen ? 1 : 0;
  });
  out.num_observable = static_cast<std::size_t>(std::count(out.observable.begin(), out.observable.end(), 1));
  return out;
}

}  // namespace insitu
