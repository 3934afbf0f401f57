#pragma once
/// @file
/// World: the true scene (objects and obstacles) as a ray-casting structure. Only the
/// simulator and the scoring may see it; the planners never link it.

#include <cstddef>
#include <limits>
#include <memory>

#include <Eigen/Core>

#include "schemas/pose.h"
#include "schemas/scene.h"

namespace insitu {

/// Which list of the scene a shape came from.
enum class ShapeSet { kObject, kObstacle };

/// The nearest surface a ray met. All vectors in the world frame W.
struct Hit {
  double distance_m = std::numeric_limits<double>::infinity();  ///< along the unit ray direction
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();                 ///< the point hit
  /// Unit geometric normal (the surface's own, not interpolated), turned to face the side the
  /// ray came from: normal_W.dot(d_W) <= 0 always. The incidence angle is acos(-normal_W . d).
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();
  bool front_face = false;  ///< the ray met the outside of the surface (the outward normal faced it)
  ShapeSet set = ShapeSet::kObject;
  int shape_index = -1;     ///< index in Scene::objects or Scene::obstacles; -1: no hit

  bool hit() const { return shape_index >= 0; }
};

/// The scene's shapes in one Embree BVH. Boxes and meshes are triangles; spheres and capped
/// cylinders are intersected analytically (their own callbacks, double precision). Every hit is
/// refined in double precision from the double origin and direction (the hit triangle's plane,
/// or the analytic surface), so ranges are exact up to rounding of the result, not to Embree's
/// float arithmetic.
///
/// The World is immutable after construction and safe to query from many threads at once. It
/// neither copies nor moves: SimScanner and others keep a pointer to it, so it stays put.
class World {
 public:
  /// Builds the BVH of every object and obstacle of `scene` (a mesh's triangles as the scene
  /// read them, Shape::mesh, already scaled, posed by Shape::X_WO; no file is read here).
  /// @throws InputError naming the scene file and the shape's json_path for a non-positive
  ///         size, radius or mesh scale.
  /// @throws std::logic_error for a mesh shape whose triangles were never read.
  /// @throws std::runtime_error if Embree fails.
  explicit World(const Scene& scene);
  ~World();
  World(World&&) = delete;
  World& operator=(World&&) = delete;
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  /// Casts one ray from o_W along d_W (any non-zero length; normalised here) and reports the
  /// nearest surface with 0 <= distance_m <= t_max_m. Returns false (and leaves *hit as a
  /// miss) if there is none. t_max_m may be +inf.
  bool cast(const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W, double t_max_m, Hit* hit) const;

  /// Casts n rays: ray i from o_W[i] along d_W[i]. o_W, d_W and hits have n entries each;
  /// hits[i].hit() tells whether ray i met a surface within t_max_m.
  void cast(std::size_t n, const Eigen::Vector3d* o_W, const Eigen::Vector3d* d_W, double t_max_m,
            Hit* hits) const;

  /// Casts n rays sharing the origin o_W (a scan): ray i along d_W[i]. d_W and hits have n entries.
  void cast_fan(const Eigen::Vector3d& o_W, std::size_t n, const Eigen::Vector3d* d_W, double t_max_m,
                Hit* hits) const;

  /// Distance (m) from p_W to the nearest surface of the shapes in `set`, or +inf if none is
  /// within max_distance_m. Surfaces, not solids: a point inside a box is at the distance of
  /// the nearest face. If closest_W is given it receives the nearest surface point.
  double distance_to_surface_m(const Eigen::Vector3d& p_W, ShapeSet set,
                               double max_distance_m = std::numeric_limits<double>::infinity(),
                               Eigen::Vector3d* closest_W = nullptr) const;

  int num_objects() const;
  int num_obstacles() const;
  std::size_t num_triangles() const;  ///< of boxes and meshes together
  /// World-frame bounds of all the shapes in `set` (empty box at the origin if there are none).
  Aabb bounds(ShapeSet set) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace insitu
