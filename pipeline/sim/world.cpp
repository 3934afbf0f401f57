#include "pipeline/sim/world.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <embree3/rtcore.h>
#include <Eigen/Geometry>

#include "schemas/error.h"

namespace insitu {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Closest point to p on triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

/// Both roots of t^2 + 2 b t + c = 0 given its discriminant b^2 - c >= 0, in increasing
/// order, without the cancellation of the textbook formula.
std::array<double, 2> quadratic_roots(double b, double c, double disc) {
  const double q = -(b + std::copysign(std::sqrt(disc), b));
  if (q == 0.0) return {-b, -b};
  const double t1 = q, t2 = c / q;
  return {std::min(t1, t2), std::max(t1, t2)};
}

/// One Embree geometry: the triangles of a box or mesh, or one analytic sphere or cylinder.
struct Geometry {
  enum class Type { kTriangles, kSphere, kCylinder };
  Type type = Type::kTriangles;
  ShapeSet set = ShapeSet::kObject;
  int shape_index = -1;

  // kTriangles, world frame: vertices, indices, and per triangle the outward plane
  // n . x = offset with n = unit((v1 - v0) x (v2 - v0)) (zero for a degenerate triangle).
  std::vector<Eigen::Vector3d> vertices_W;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<Eigen::Vector4d> planes_W;

  // kSphere, kCylinder: centre, radius; kCylinder: half height and axes (column 2 = axis).
  Eigen::Vector3d center_W = Eigen::Vector3d::Zero();
  double radius_m = 0.0;
  double half_height_m = 0.0;
  Eigen::Matrix3d R_WO = Eigen::Matrix3d::Identity();

  Aabb bounds_W;

  /// Nearest intersection with t in [t_min, t_max] of the ray o + t u (u unit) with the analytic
  /// surface; *n_W is the outward unit normal there.
  bool intersect_analytic(const Eigen::Vector3d& o, const Eigen::Vector3d& u, double t_min, double t_max,
                          double* t, Eigen::Vector3d* n_W) const {
    if (type == Type::kSphere) {
      const Eigen::Vector3d oc = o - center_W;
      const double b = oc.dot(u);
      const double disc = radius_m * radius_m - oc.cross(u).squaredNorm();
      if (disc < 0.0) return false;
      const double c = oc.squaredNorm() - radius_m * radius_m;
      for (double root : quadratic_roots(b, c, disc)) {
        if (root >= t_min && root <= t_max) {
          *t = root;
          *n_W = (oc + root * u).normalized();
          return true;
        }
      }
      return false;
    }
    // Capped cylinder, in its own frame O: axis z, |z| <= h, x^2 + y^2 <= r^2.
    const Eigen::Vector3d o_O = R_WO.transpose() * (o - center_W);
    const Eigen::Vector3d u_O = R_WO.transpose() * u;
    const double r = radius_m, h = half_height_m;
    double best = kInf;
    Eigen::Vector3d n_O = Eigen::Vector3d::Zero();
    const double a = u_O.x() * u_O.x() + u_O.y() * u_O.y();
    if (a > 0.0) {
      const double cross = o_O.x() * u_O.y() - o_O.y() * u_O.x();
      const double disc = a * r * r - cross * cross;  // (b^2 - a c) by Lagrange's identity
      if (disc >= 0.0) {
        const double b = o_O.x() * u_O.x() + o_O.y() * u_O.y();
        const double c = o_O.x() * o_O.x() + o_O.y() * o_O.y() - r * r;
        // Roots of a t^2 + 2 b t + c: divide through by a.
        for (double root : quadratic_roots(b / a, c / a, disc / (a * a))) {
          if (root < t_min || root > t_max || root >= best) continue;
          const Eigen::Vector3d p = o_O + root * u_O;
          if (std::abs(p.z()) > h) continue;
          best = root;
          n_O = Eigen::Vector3d(p.x(), p.y(), 0.0).normalized();
          break;
        }
      }
    }
    if (u_O.z() != 0.0) {
      for (double s : {-1.0, 1.0}) {
        const double root = (s * h - o_O.z()) / u_O.z();
        if (root < t_min || root > t_max || root >= best) continue;
        const Eigen::Vector3d p = o_O + root * u_O;
        if (p.x() * p.x() + p.y() * p.y() > r * r) continue;
        best = root;
        n_O = Eigen::Vector3d(0.0, 0.0, s);
      }
    }
    if (best == kInf) return false;
    *t = best;
    *n_W = R_WO * n_O;
    return true;
  }

  /// Closest point to p_W on primitive prim_id's surface.
  Eigen::Vector3d closest_point(unsigned prim_id, const Eigen::Vector3d& p_W) const {
    if (type == Type::kTriangles) {
      const Eigen::Vector3i& tri = triangles[prim_id];
      return closest_on_triangle(p_W, vertices_W[tri[0]], vertices_W[tri[1]], vertices_W[tri[2]]);
    }
    if (type == Type::kSphere) {
      const Eigen::Vector3d v = p_W - center_W;
      const double n = v.norm();
      return center_W + radius_m * (n > 0.0 ? Eigen::Vector3d(v / n) : Eigen::Vector3d::UnitZ());
    }
    const Eigen::Vector3d p = R_WO.transpose() * (p_W - center_W);
    const double r = radius_m, h = half_height_m;
    const double rho = std::hypot(p.x(), p.y());
    const Eigen::Vector2d radial = rho > 0.0 ? Eigen::Vector2d(p.x() / rho, p.y() / rho) : Eigen::Vector2d(1.0, 0.0);
    Eigen::Vector3d q;
    if (rho <= r && std::abs(p.z()) <= h) {  // inside: the nearer of the side and a cap
      if (r - rho < h - std::abs(p.z())) q << r * radial, p.z();
      else q << p.x(), p.y(), std::copysign(h, p.z());
    } else if (rho > r) {
      q << r * radial, std::clamp(p.z(), -h, h);
    } else {
      q << p.x(), p.y(), std::copysign(h, p.z());
    }
    return center_W + R_WO * q;
  }
};

// ---- Embree callbacks for the analytic shapes ---------------------------------------------------

void bounds_callback(const RTCBoundsFunctionArguments* args) {
  const auto* g = static_cast<const Geometry*>(args->geometryUserPtr);
  // Rounded outward to float so that the float box contains the double one.
  const Eigen::Vector3d pad = 1e-6 * (Eigen::Vector3d::Ones() + g->bounds_W.max.cwiseAbs().cwiseMax(g->bounds_W.min.cwiseAbs()));
  RTCBounds* b = args->bounds_o;
  b->lower_x = static_cast<float>(g->bounds_W.min.x() - pad.x());
  b->lower_y = static_cast<float>(g->bounds_W.min.y() - pad.y());
  b->lower_z = static_cast<float>(g->bounds_W.min.z() - pad.z());
  b->upper_x = static_cast<float>(g->bounds_W.max.x() + pad.x());
  b->upper_y = static_cast<float>(g->bounds_W.max.y() + pad.y());
  b->upper_z = static_cast<float>(g->bounds_W.max.z() + pad.z());
}

void intersect_callback(const RTCIntersectFunctionNArguments* args) {
  const auto* g = static_cast<const Geometry*>(args->geometryUserPtr);
  const unsigned n = args->N;
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, n);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, n);
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] == 0) continue;
    const Eigen::Vector3d o(RTCRayN_org_x(ray, n, i), RTCRayN_org_y(ray, n, i), RTCRayN_org_z(ray, n, i));
    const Eigen::Vector3d d(RTCRayN_dir_x(ray, n, i), RTCRayN_dir_y(ray, n, i), RTCRayN_dir_z(ray, n, i));
    const double length = d.norm();
    if (length == 0.0) continue;
    double t = 0.0;
    Eigen::Vector3d normal;
    // Embree's t is in units of its (float, not exactly unit) direction.
    if (!g->intersect_analytic(o, d / length, RTCRayN_tnear(ray, n, i) * length, RTCRayN_tfar(ray, n, i) * length,
                               &t, &normal)) {
      continue;
    }
    RTCRayN_tfar(ray, n, i) = static_cast<float>(t / length);
    RTCHitN_Ng_x(hit, n, i) = static_cast<float>(normal.x());
    RTCHitN_Ng_y(hit, n, i) = static_cast<float>(normal.y());
    RTCHitN_Ng_z(hit, n, i) = static_cast<float>(normal.z());
    RTCHitN_u(hit, n, i) = 0.0f;
    RTCHitN_v(hit, n, i) = 0.0f;
    RTCHitN_primID(hit, n, i) = args->primID;
    RTCHitN_geomID(hit, n, i) = args->geomID;
    RTCHitN_instID(hit, n, i, 0) = args->context->instID[0];
  }
}

void occluded_callback(const RTCOccludedFunctionNArguments* args) {
  const auto* g = static_cast<const Geometry*>(args->geometryUserPtr);
  const unsigned n = args->N;
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] == 0) continue;
    const Eigen::Vector3d o(RTCRayN_org_x(args->ray, n, i), RTCRayN_org_y(args->ray, n, i), RTCRayN_org_z(args->ray, n, i));
    const Eigen::Vector3d d(RTCRayN_dir_x(args->ray, n, i), RTCRayN_dir_y(args->ray, n, i), RTCRayN_dir_z(args->ray, n, i));
    const double length = d.norm();
    double t = 0.0;
    Eigen::Vector3d normal;
    if (length > 0.0 && g->intersect_analytic(o, d / length, RTCRayN_tnear(args->ray, n, i) * length,
                                              RTCRayN_tfar(args->ray, n, i) * length, &t, &normal)) {
      RTCRayN_tfar(args->ray, n, i) = -std::numeric_limits<float>::infinity();
    }
  }
}

/// A float query radius that covers `d_m` around the double point p_W despite Embree's float
/// copy of the point.
float query_radius(double d_m, const Eigen::Vector3d& p_W) {
  if (std::isinf(d_m)) return std::numeric_limits<float>::infinity();
  return static_cast<float>(d_m * (1.0 + 1e-6) + 1e-6 * (1.0 + p_W.cwiseAbs().maxCoeff()));
}

struct QueryState {
  const std::vector<Geometry>* geometries;
  ShapeSet set;
  Eigen::Vector3d p_W;
  double best_m;
  Eigen::Vector3d closest_W;
};

bool point_query_callback(RTCPointQueryFunctionArguments* args) {
  auto* s = static_cast<QueryState*>(args->userPtr);
  const Geometry& g = (*s->geometries)[args->geomID];
  if (g.set != s->set) return false;
  const Eigen::Vector3d q = g.closest_point(args->primID, s->p_W);
  const double d = (q - s->p_W).norm();
  if (d >= s->best_m) return false;
  s->best_m = d;
  s->closest_W = q;
  const float radius = query_radius(d, s->p_W);
  if (radius >= args->query->radius) return false;
  args->query->radius = radius;
  return true;
}

float float_above(double t) {
  if (std::isinf(t)) return std::numeric_limits<float>::infinity();
  const float f = static_cast<float>(t);
  return std::nextafter(f, std::numeric_limits<float>::infinity());
}

// The unit cube's corners (i & 1, i >> 1 & 1, i >> 2 & 1) and its faces counter-clockwise seen
// from outside, as two triangles each.
constexpr std::array<std::array<int, 3>, 12> kBoxTriangles = {{
    {0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
    {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}}};

void grow(Aabb* box, bool* empty, const Aabb& other) {
  if (*empty) { *box = other; *empty = false; return; }
  box->min = box->min.cwiseMin(other.min);
  box->max = box->max.cwiseMax(other.max);
}

}  // namespace

struct World::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Geometry> geometries;  // index = Embree geomID
  int num_objects = 0;
  int num_obstacles = 0;
  std::size_t num_triangles = 0;
  std::array<Aabb, 2> bounds{};
  std::string embree_error;
  int packet_width = 1;  // the widest ray packet the CPU runs natively (16, 8, 4) or 1

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  void check_embree(const char* what) {
    const RTCError code = rtcGetDeviceError(device);
    if (code != RTC_ERROR_NONE) {
      throw std::runtime_error(std::string("Embree failed in ") + what + ": " +
                               (embree_error.empty() ? "error " + std::to_string(code) : embree_error));
    }
  }

  /// Turns Embree's answer for one ray (origin o, unit direction u) into a Hit.
  bool finish(const RTCRayHit& rh, const Eigen::Vector3d& o, const Eigen::Vector3d& u, double t_max, Hit* hit) const {
    *hit = Hit{};
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    const Geometry& g = geometries[rh.hit.geomID];
    const double t_embree = rh.ray.tfar;  // u is unit to within float rounding, so t is metres
    // Embree's answer in float, kept only if the double-precision one below fails (a
    // degenerate triangle, or a graze that double precision calls a miss).
    double t = t_embree;
    Eigen::Vector3d outward;
    bool refined = false;
    const double tolerance = 1e-4 * (1.0 + t_embree);
    if (g.type == Geometry::Type::kTriangles) {
      const Eigen::Vector4d& plane = g.planes_W[rh.hit.primID];
      const Eigen::Vector3d n = plane.head<3>();
      const double denom = n.dot(u);
      if (denom != 0.0) {
        const double t_plane = (plane[3] - n.dot(o)) / denom;
        if (std::abs(t_plane - t_embree) <= tolerance) t = t_plane;
        outward = n;
        refined = true;
      }
    } else {
      refined = g.intersect_analytic(o, u, std::max(0.0, t_embree - tolerance), t_embree + tolerance, &t, &outward);
    }
    if (!refined) {
      t = t_embree;
      outward = Eigen::Vector3d(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z).normalized();
    }
    if (t > t_max) return false;
    hit->distance_m = std::max(t, 0.0);
    hit->p_W = o + hit->distance_m * u;
    hit->front_face = outward.dot(u) < 0.0;
    hit->normal_W = hit->front_face ? outward : Eigen::Vector3d(-outward);
    hit->set = g.set;
    hit->shape_index = g.shape_index;
    return true;
  }

  bool cast_one(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, Hit* hit) const {
    *hit = Hit{};
    const double length = d.norm();
    if (!(length > 0.0) || !std::isfinite(length) || !(t_max >= 0.0)) return false;
    const Eigen::Vector3d u = d / length;
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit rh;
    rh.ray.org_x = static_cast<float>(o.x());
    rh.ray.org_y = static_cast<float>(o.y());
    rh.ray.org_z = static_cast<float>(o.z());
    rh.ray.dir_x = static_cast<float>(u.x());
    rh.ray.dir_y = static_cast<float>(u.y());
    rh.ray.dir_z = static_cast<float>(u.z());
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = float_above(t_max);
    rh.ray.time = 0.0f;
    rh.ray.mask = 0xFFFFFFFFu;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &rh);
    return finish(rh, o, u, t_max, hit);
  }

  /// Rays i = 0..n-1 from o[i * o_stride] along d[i], in packets of packet_width.
  void cast_many(std::size_t n, const Eigen::Vector3d* o, std::size_t o_stride, const Eigen::Vector3d* d,
                 double t_max, Hit* hits) const {
    switch (packet_width) {
      case 16: return cast_packets<RTCRayHit16, 16>(n, o, o_stride, d, t_max, hits, rtcIntersect16);
      case 8: return cast_packets<RTCRayHit8, 8>(n, o, o_stride, d, t_max, hits, rtcIntersect8);
      case 4: return cast_packets<RTCRayHit4, 4>(n, o, o_stride, d, t_max, hits, rtcIntersect4);
      default:
        for (std::size_t i = 0; i < n; ++i) cast_one(o[i * o_stride], d[i], t_max, &hits[i]);
    }
  }

  // Neighbouring rays of a scan are coherent: Embree traverses a packet of them together,
  // about twice as fast as one by one (bench/scanner_bench.cpp).
  template <typename RayHitK, std::size_t K>
  void cast_packets(std::size_t n, const Eigen::Vector3d* o, std::size_t o_stride, const Eigen::Vector3d* d,
                    double t_max, Hit* hits,
                    void (*intersect)(const int*, RTCScene, RTCIntersectContext*, RayHitK*)) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    const float tfar = t_max >= 0.0 ? float_above(t_max) : -1.0f;
    alignas(64) RayHitK packet;
    alignas(64) int valid[K];
    std::array<Eigen::Vector3d, K> u;
    for (std::size_t i0 = 0; i0 < n; i0 += K) {
      const std::size_t m = std::min(K, n - i0);
      for (std::size_t j = 0; j < K; ++j) {
        const std::size_t i = i0 + std::min(j, m - 1);  // padding lanes repeat the last ray, masked off
        const Eigen::Vector3d& origin = o[i * o_stride];
        const double length = d[i].norm();
        const bool usable = j < m && length > 0.0 && std::isfinite(length) && origin.allFinite();
        valid[j] = usable ? -1 : 0;
        u[j] = usable ? Eigen::Vector3d(d[i] / length) : Eigen::Vector3d::UnitZ();
        packet.ray.org_x[j] = static_cast<float>(origin.x());
        packet.ray.org_y[j] = static_cast<float>(origin.y());
        packet.ray.org_z[j] = static_cast<float>(origin.z());
        packet.ray.dir_x[j] = static_cast<float>(u[j].x());
        packet.ray.dir_y[j] = static_cast<float>(u[j].y());
        packet.ray.dir_z[j] = static_cast<float>(u[j].z());
        packet.ray.tnear[j] = 0.0f;
        packet.ray.tfar[j] = tfar;
        packet.ray.time[j] = 0.0f;
        packet.ray.mask[j] = 0xFFFFFFFFu;
        packet.ray.id[j] = static_cast<unsigned>(j);
        packet.ray.flags[j] = 0;
        packet.hit.geomID[j] = RTC_INVALID_GEOMETRY_ID;
        packet.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
      }
      intersect(valid, scene, &context, &packet);
      for (std::size_t j = 0; j < m; ++j) {
        RTCRayHit rh;
        rh.ray.tfar = packet.ray.tfar[j];
        rh.hit.Ng_x = packet.hit.Ng_x[j];
        rh.hit.Ng_y = packet.hit.Ng_y[j];
        rh.hit.Ng_z = packet.hit.Ng_z[j];
        rh.hit.primID = packet.hit.primID[j];
        rh.hit.geomID = valid[j] ? packet.hit.geomID[j] : RTC_INVALID_GEOMETRY_ID;
        finish(rh, o[(i0 + j) * o_stride], u[j], t_max, &hits[i0 + j]);
      }
    }
  }

  void add_triangles(ShapeSet set, int index, std::vector<Eigen::Vector3d> vertices_W,
                     std::vector<Eigen::Vector3i> triangles) {
    Geometry g;
    g.type = Geometry::Type::kTriangles;
    g.set = set;
    g.shape_index = index;
    g.vertices_W = std::move(vertices_W);
    g.triangles = std::move(triangles);
    g.planes_W.reserve(g.triangles.size());
    for (const Eigen::Vector3i& tri : g.triangles) {
      const Eigen::Vector3d& a = g.vertices_W[tri[0]];
      Eigen::Vector3d n = (g.vertices_W[tri[1]] - a).cross(g.vertices_W[tri[2]] - a);
      const double norm = n.norm();
      n = norm > 0.0 ? Eigen::Vector3d(n / norm) : Eigen::Vector3d::Zero();
      g.planes_W.emplace_back(n.x(), n.y(), n.z(), n.dot(a));
    }
    g.bounds_W.min = g.bounds_W.max = g.vertices_W.front();
    for (const Eigen::Vector3d& v : g.vertices_W) {
      g.bounds_W.min = g.bounds_W.min.cwiseMin(v);
      g.bounds_W.max = g.bounds_W.max.cwiseMax(v);
    }

    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), g.vertices_W.size()));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), g.triangles.size()));
    check_embree("rtcSetNewGeometryBuffer");
    for (std::size_t i = 0; i < g.vertices_W.size(); ++i) {
      for (int k = 0; k < 3; ++k) vb[3 * i + k] = static_cast<float>(g.vertices_W[i][k]);
    }
    for (std::size_t i = 0; i < g.triangles.size(); ++i) {
      for (int k = 0; k < 3; ++k) ib[3 * i + k] = static_cast<unsigned>(g.triangles[i][k]);
    }
    rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_HIGH);
    rtcCommitGeometry(geom);
    rtcAttachGeometryByID(scene, geom, static_cast<unsigned>(geometries.size()));
    rtcReleaseGeometry(geom);
    check_embree("adding a triangle geometry");
    num_triangles += g.triangles.size();
    geometries.push_back(std::move(g));
  }

  void add_analytic(Geometry g) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(geom, 1);
    rtcSetGeometryBoundsFunction(geom, bounds_callback, nullptr);
    rtcSetGeometryIntersectFunction(geom, intersect_callback);
    rtcSetGeometryOccludedFunction(geom, occluded_callback);
    rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_HIGH);
    geometries.push_back(std::move(g));
    rtcSetGeometryUserData(geom, &geometries.back());  // stable: reserved for every shape
    rtcCommitGeometry(geom);
    rtcAttachGeometryByID(scene, geom, static_cast<unsigned>(geometries.size() - 1));
    rtcReleaseGeometry(geom);
    check_embree("adding a user geometry");
  }

  void add_shape(const Scene& scene_in, const Shape& shape, ShapeSet set, int index) {
    const std::string where = shape.json_path.empty()
                                  ? (set == ShapeSet::kObject ? "/objects/" : "/obstacles/") + std::to_string(index)
                                  : shape.json_path;
    const auto bad = [&](const std::string& message) { return InputError(scene_in.file.string(), where, message); };
    const Pose& X = shape.X_WO;
    switch (shape.kind) {
      case Shape::Kind::kBox: {
        if (!(shape.box_size_m.array() > 0.0).all() || !shape.box_size_m.allFinite()) {
          throw bad("box size must be positive");
        }
        std::vector<Eigen::Vector3d> v(8);
        for (int i = 0; i < 8; ++i) {
          const Eigen::Vector3d corner((i & 1) - 0.5, ((i >> 1) & 1) - 0.5, ((i >> 2) & 1) - 0.5);
          v[i] = X * corner.cwiseProduct(shape.box_size_m);
        }
        std::vector<Eigen::Vector3i> t;
        for (const auto& tri : kBoxTriangles) t.emplace_back(tri[0], tri[1], tri[2]);
        add_triangles(set, index, std::move(v), std::move(t));
        break;
      }
      case Shape::Kind::kMesh: {
        if (!(shape.mesh_scale > 0.0) || !std::isfinite(shape.mesh_scale)) throw bad("mesh scale must be positive");
        const TriangleMesh& mesh = shape.mesh_triangles();
        std::vector<Eigen::Vector3d> v(static_cast<std::size_t>(mesh.num_vertices()));
        for (int i = 0; i < mesh.num_vertices(); ++i) v[i] = X * mesh.vertices.col(i).cast<double>();
        std::vector<Eigen::Vector3i> t(static_cast<std::size_t>(mesh.num_triangles()));
        for (int i = 0; i < mesh.num_triangles(); ++i) t[i] = mesh.triangles.col(i);
        add_triangles(set, index, std::move(v), std::move(t));
        break;
      }
      case Shape::Kind::kSphere: {
        if (!(shape.radius_m > 0.0) || !std::isfinite(shape.radius_m)) throw bad("sphere radius must be positive");
        Geometry g;
        g.type = Geometry::Type::kSphere;
        g.set = set;
        g.shape_index = index;
        g.center_W = X.translation();
        g.radius_m = shape.radius_m;
        g.bounds_W.min = g.center_W.array() - g.radius_m;
        g.bounds_W.max = g.center_W.array() + g.radius_m;
        add_analytic(std::move(g));
        break;
      }
      case Shape::Kind::kCylinder: {
        if (!(shape.radius_m > 0.0) || !std::isfinite(shape.radius_m)) throw bad("cylinder radius must be positive");
        if (!(shape.height_m > 0.0) || !std::isfinite(shape.height_m)) throw bad("cylinder height must be positive");
        Geometry g;
        g.type = Geometry::Type::kCylinder;
        g.set = set;
        g.shape_index = index;
        g.center_W = X.translation();
        g.R_WO = X.linear();
        g.radius_m = shape.radius_m;
        g.half_height_m = 0.5 * shape.height_m;
        // Extent along world axis i: h |a_i| + r sqrt(1 - a_i^2), a = the axis.
        const Eigen::Vector3d axis = g.R_WO.col(2);
        Eigen::Vector3d extent;
        for (int i = 0; i < 3; ++i) {
          extent[i] = g.half_height_m * std::abs(axis[i]) + g.radius_m * std::sqrt(std::max(0.0, 1.0 - axis[i] * axis[i]));
        }
        g.bounds_W.min = g.center_W - extent;
        g.bounds_W.max = g.center_W + extent;
        add_analytic(std::move(g));
        break;
      }
    }
  }
};

World::World(const Scene& scene) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.device = rtcNewDevice(nullptr);
  if (!m.device) throw std::runtime_error("Embree: cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  rtcSetDeviceErrorFunction(
      m.device, [](void* user, RTCError, const char* message) { static_cast<Impl*>(user)->embree_error = message; },
      &m);
  m.scene = rtcNewScene(m.device);
  rtcSetSceneFlags(m.scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_HIGH);
  m.check_embree("rtcNewScene");
  m.geometries.reserve(scene.objects.size() + scene.obstacles.size());  // one geometry per shape

  for (int i = 0; i < static_cast<int>(scene.objects.size()); ++i) m.add_shape(scene, scene.objects[i], ShapeSet::kObject, i);
  for (int i = 0; i < static_cast<int>(scene.obstacles.size()); ++i) m.add_shape(scene, scene.obstacles[i], ShapeSet::kObstacle, i);
  m.num_objects = static_cast<int>(scene.objects.size());
  m.num_obstacles = static_cast<int>(scene.obstacles.size());

  std::array<bool, 2> empty{true, true};
  for (const Geometry& g : m.geometries) {
    const int s = g.set == ShapeSet::kObject ? 0 : 1;
    grow(&m.bounds[s], &empty[s], g.bounds_W);
  }
  rtcCommitScene(m.scene);
  m.check_embree("rtcCommitScene");
  rtcSetDeviceErrorFunction(m.device, nullptr, nullptr);  // queries may run on many threads
  if (rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED)) m.packet_width = 16;
  else if (rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED)) m.packet_width = 8;
  else if (rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED)) m.packet_width = 4;
}

World::~World() = default;

bool World::cast(const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W, double t_max_m, Hit* hit) const {
  return impl_->cast_one(o_W, d_W, t_max_m, hit);
}

void World::cast(std::size_t n, const Eigen::Vector3d* o_W, const Eigen::Vector3d* d_W, double t_max_m,
                 Hit* hits) const {
  impl_->cast_many(n, o_W, 1, d_W, t_max_m, hits);
}

void World::cast_fan(const Eigen::Vector3d& o_W, std::size_t n, const Eigen::Vector3d* d_W, double t_max_m,
                     Hit* hits) const {
  impl_->cast_many(n, &o_W, 0, d_W, t_max_m, hits);
}

double World::distance_to_surface_m(const Eigen::Vector3d& p_W, ShapeSet set, double max_distance_m,
                                    Eigen::Vector3d* closest_W) const {
  QueryState state{&impl_->geometries, set, p_W, kInf, p_W};
  RTCPointQuery query;
  query.x = static_cast<float>(p_W.x());
  query.y = static_cast<float>(p_W.y());
  query.z = static_cast<float>(p_W.z());
  query.time = 0.0f;
  query.radius = query_radius(max_distance_m, p_W);
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(impl_->scene, &query, &context, point_query_callback, &state);
  if (!(state.best_m <= max_distance_m)) return kInf;
  if (closest_W) *closest_W = state.closest_W;
  return state.best_m;
}

int World::num_objects() const { return impl_->num_objects; }
int World::num_obstacles() const { return impl_->num_obstacles; }
std::size_t World::num_triangles() const { return impl_->num_triangles; }
Aabb World::bounds(ShapeSet set) const { return impl_->bounds[set == ShapeSet::kObject ? 0 : 1]; }

}  // namespace insitu
