// BVH traversal over the flattened scene: closest hit and any hit, one ray per
// work-item (bvh_traverse) or packets of BVH_PACKET coherent rays per
// work-item (bvh_traverse_packet, below; same results bit for bit), device
// functions only. The tree is the 4-wide BvhCell array of
// kernels/shared/geometry.h (host/flatten/bvh.h, build_wide_bvh, writes it).
//
// PoCL does not vectorise a branchy per-ray loop across work-items, so the
// SIMD is written out within the ray (BENCHMARKS.md, "Ray throughput against Embree"): one
// float4 slab test covers a node's four children, one float4 watertight test
// (tri_intersect4) a leaf block's four triangles.
//
// Order: when a ray enters one child, it goes there directly; when it enters
// several, they are sorted by entry distance with a four-lane sorting network
// and written to the stack in one go, farthest first, and the nearest is
// visited next. A popped node that lies beyond the
// closest hit so far is skipped without touching its box again (MEASURED.md:
// distance ordering doubled the any-hit rate on PoCL).
//
// Box test: slabs with a precomputed inverse direction. Direction components
// below 1e-30 in magnitude are replaced by +-1e-30 before inverting, so the
// inverse stays finite and (lo - o) * inv never forms 0 * inf = NaN. The far
// distance is widened by 1 + 2 gamma(3) (pbrt's robust slab test), so
// rounding never culls a box that the ray grazes or that is flat. An empty
// child slot has NaN corners: every min/max below is (a < b ? a : b) or
// (a > b ? a : b), which returns b when either is NaN, and the NaN-carrying
// operand is always b, so the slot's entry distance is NaN and `tn <= tf`
// rejects it.
//
// Stack: BVH_STACK_SIZE entries (kernels/shared/geometry.h); build_wide_bvh
// refuses a tree deep enough to overflow it.
//
// Primitive kinds are compiled in by TOF_HAS_TRIANGLES, TOF_HAS_SPHERES,
// TOF_HAS_DISKS, TOF_HAS_CYLINDERS; alpha cut-outs on triangles by
// TOF_HAS_ALPHA (a rejected candidate is skipped and traversal goes on).
#ifndef TOF_BVH_CL
#define TOF_BVH_CL

#include "shared/geometry.h"
#include "common/ray_offset.cl"
#include "common/intersect.cl"
#include "common/scene.cl"  // the buffers the traversal (and the alpha test) reads

#define BVH_BOX_FAR_SCALE 1.00000036f  // 1 + 2 gamma(3), gamma(n) = n eps / (1 - n eps)
#define BVH4_BLOCKS_MASK ((1u << BVH4_CELL_SHIFT) - 1u)

#if defined(TOF_HAS_SPHERES) || defined(TOF_HAS_DISKS) || defined(TOF_HAS_CYLINDERS)
#define BVH_HAS_QUADRICS 1
#endif

#ifdef TOF_HAS_ALPHA
// Defined in kernels/common/alpha.cl, which every kernel that traverses
// includes: true when the triangle `ref`'s alpha texture (shadow: or its
// shadowalpha texture) is exactly 0 at barycentrics (b1, b2).
bool alpha_rejects(const Scene* g, uint ref, float b1, float b2, bool shadow);
#endif

inline float3 bvh_safe_inverse(float3 d) {
  float3 tiny = copysign((float3)(1e-30f), d);
  return 1.0f / select(d, tiny, fabs(d) < 1e-30f);
}

// min/max as plain compare-and-select (one vminps/vmaxps each): OpenCL's
// fmin/fmax add NaN handling that doubled the instruction count of the box
// test. Both return b when a or b is NaN (the empty-slot rule above).
TOF_HOT float4 bvh_min4(float4 a, float4 b) { return select(b, a, a < b); }
TOF_HOT float4 bvh_max4(float4 a, float4 b) { return select(b, a, a > b); }
TOF_HOT float bvh_minf(float a, float b) { return a < b ? a : b; }

// One compare-exchange stage of the descending sort: lanes in `low` keep the
// larger of (key, partner key), the others the smaller; the payload follows.
TOF_HOT void bvh_sort_stage(float4* key, uint4* ref, float4 pkey, uint4 pref, int4 low) {
  int4 take = select(pkey < *key, pkey > *key, low);
  *key = select(*key, pkey, take);
  *ref = select(*ref, pref, take);
}
// Sorts the four (key, ref) lanes by descending key (network (0,1)(2,3),
// (0,2)(1,3), (1,2)).
TOF_HOT void bvh_sort4_desc(float4* key, uint4* ref) {
  bvh_sort_stage(key, ref, (*key).yxwz, (*ref).yxwz, (int4)(-1, 0, -1, 0));
  bvh_sort_stage(key, ref, (*key).zwxy, (*ref).zwxy, (int4)(-1, -1, 0, 0));
  bvh_sort_stage(key, ref, (*key).xzyw, (*ref).xzyw, (int4)(0, -1, 0, 0));
}

// The ray as the traversal needs it: origin and inverse direction for the
// slab tests, the watertight set-up for the triangle blocks.
typedef struct {
  float3 o, d, inv;
  Tri4Ray tr;
} BvhRay;

// Closest-hit bookkeeping, shared with the packet traversal below. The
// winner is the lexicographically smallest (t, primitive reference) among all
// candidates with tmin < t < tmax, whatever the order in which nodes and lanes
// are visited: on exactly equal t the smaller reference wins. For that, once
// a hit is known, the primitive tests run against a cull distance a little
// beyond it (bvh_cull_after: 1 + 2^-19 relative and at least one ulp, well
// above the few ulps by which the tests' scaled comparisons can round), so a
// candidate at exactly the current best distance is still reported, and the
// (t, ref) comparison decides. Without exact ties the result is the unique
// nearest hit, as before.
TOF_HOT float bvh_cull_after(float best, float tmax) {
  return bvh_minf(tmax, next_float_up(best * 1.000002f));
}
TOF_HOT bool bvh_better(float t, uint ref, float best_t, uint best_ref) {
  return t < best_t || (t == best_t && ref < best_ref);
}

// Of the lanes in ok, the one with the smallest (t, ref); returns its index
// and sets *t and *ref. ok must have a lane set.
TOF_HOT int bvh_pick_lane(int4 ok, float4 t4, uint4 refs, float* t, uint* ref) {
  float4 tc = select((float4)(INFINITY), t4, ok);
  float m = bvh_minf(bvh_minf(tc.x, tc.y), bvh_minf(tc.z, tc.w));
  uint4 rc = select((uint4)(0xFFFFFFFFu), refs, as_uint4(ok & (tc == m)));
  uint r = min(min(rc.x, rc.y), min(rc.z, rc.w));
  *t = m;
  *ref = r;
  int4 sel = ok & (tc == m) & (refs == r);
  return sel.x ? 0 : (sel.y ? 1 : (sel.z ? 2 : 3));
}

// Traversal shared by both queries; any_hit is a constant at each call site,
// so the compiler keeps one specialised loop per query. Closest: fills *hit
// with the smallest (t, ref) hit (see above) and returns whether there was
// one. Any hit: returns true at the first hit, *hit untouched.
// The stack (BVH_STACK_SIZE entries each) is the caller's, so that a stage
// kernel with both traversals keeps one (PoCL's CPU work-groups hold every
// work-item's private arrays on one 8 MiB thread stack: at the default local
// size of 4096 a work-item has about 2 KiB).
TOF_HOT bool bvh_traverse_stack(const Scene* g, float3 o, float3 d, float tmin, float tmax,
                                const bool any_hit, Hit* hit, uint* stack_node, float* stack_t) {
  BvhRay r;
  r.o = o;
  r.d = d;
  r.inv = bvh_safe_inverse(d);
  r.tr = tri4_ray_setup(o, d);
  int sp = 0;
  bool found = false;
  const float tlimit = tmax;  // tmax below is the cull distance
  float best_t = INFINITY, best_u = 0.0f, best_v = 0.0f;
  uint best_ref = 0xFFFFFFFFu;
  uint node = 0u;  // the root: the inner node at cell 0
  while (true) {
    if ((node & BVH4_BLOCKS_MASK) == 0u) {
      __global const float4* n = g->nodes + (node >> BVH4_CELL_SHIFT);
      float4 t0 = (n[0] - r.o.x) * r.inv.x, t1 = (n[1] - r.o.x) * r.inv.x;
      float4 tnx = bvh_min4(t0, t1), tfx = bvh_max4(t0, t1);
      t0 = (n[2] - r.o.y) * r.inv.y;
      t1 = (n[3] - r.o.y) * r.inv.y;
      float4 tny = bvh_min4(t0, t1), tfy = bvh_max4(t0, t1);
      t0 = (n[4] - r.o.z) * r.inv.z;
      t1 = (n[5] - r.o.z) * r.inv.z;
      float4 tnz = bvh_min4(t0, t1), tfz = bvh_max4(t0, t1);
      float4 tn = bvh_max4((float4)(tmin), bvh_max4(tnx, bvh_max4(tny, tnz)));
      float4 tf = bvh_min4((float4)(tmax), bvh_min4(tfx, bvh_min4(tfy, tfz))) * BVH_BOX_FAR_SCALE;
      int4 entered = tn <= tf;
      int count = -(entered.x + entered.y + entered.z + entered.w);
      if (count == 1) {  // one child entered (the common case): no sort, no stack
        uint4 only = as_uint4(n[6]) & as_uint4(entered);
        node = only.x | only.y | only.z | only.w;
        continue;
      }
      if (count > 1) {
        // Write all four lanes, farthest first (missed lanes sort last and
        // lie above the new top), then visit the nearest.
        float4 key = select((float4)(-INFINITY), tn, entered);
        uint4 ref = as_uint4(n[6]);
        bvh_sort4_desc(&key, &ref);
        vstore4(key, 0, stack_t + sp);
        vstore4(ref, 0, stack_node + sp);
        sp += count - 1;
        node = stack_node[sp];
        continue;
      }
    } else {
      __global const float4* blk = g->nodes + (node >> BVH4_CELL_SHIFT);
      uint blocks = node & BVH4_BLOCKS_MASK;
      for (uint b = 0; b < blocks; ++b, blk += BVH4_BLOCK_CELLS) {
#ifdef TOF_HAS_TRIANGLES
        float4 t4, u4, v4;
        int4 ok = tri_intersect4(&r.tr, blk, tmin, tmax, &t4, &u4, &v4);
#ifdef TOF_HAS_ALPHA
        // Cut-outs: candidates in (t, ref) order; one the alpha texture
        // rejects is dropped and the next one tried, as if its triangle were
        // absent.
        while (any(ok)) {
          float m;
          uint mref;
          int lane = bvh_pick_lane(ok, t4, as_uint4(blk[9]), &m, &mref);
          if (!any_hit && !bvh_better(m, mref, best_t, best_ref)) break;
          if (alpha_rejects(g, mref, u4[lane], v4[lane], any_hit)) {
            ok = select(ok, (int4)(0), (int4)(0, 1, 2, 3) == (int4)(lane));
            continue;
          }
          if (any_hit) return true;
          best_t = m;
          best_ref = mref;
          best_u = u4[lane];
          best_v = v4[lane];
          tmax = bvh_cull_after(m, tlimit);
          found = true;
          break;
        }
#else
        if (any(ok)) {
          if (any_hit) return true;
          float m;
          uint mref;
          int lane = bvh_pick_lane(ok, t4, as_uint4(blk[9]), &m, &mref);
          if (bvh_better(m, mref, best_t, best_ref)) {
            best_t = m;
            best_ref = mref;
            best_u = u4[lane];
            best_v = v4[lane];
            tmax = bvh_cull_after(m, tlimit);
            found = true;
          }
        }
#endif
#endif
#ifdef BVH_HAS_QUADRICS
        uint4 refs = as_uint4(blk[9]);
        uint4 kind = refs >> PRIM_KIND_SHIFT;
        int4 quadric = (kind >= PRIM_SPHERE) & (kind <= PRIM_CYLINDER);
        if (any(quadric)) {
          for (int lane = 0; lane < 4; ++lane) {
            if (!quadric[lane]) continue;
            uint ref = refs[lane];
            float t, u, v;
            if (quadric_intersect_range(&g->quadrics[PRIM_INDEX(ref)], PRIM_KIND(ref), o, d, tmin,
                                        tmax, &t, &u, &v)) {
              if (any_hit) return true;
              if (bvh_better(t, ref, best_t, best_ref)) {
                best_t = t;
                best_ref = ref;
                best_u = u;
                best_v = v;
                tmax = bvh_cull_after(t, tlimit);
                found = true;
              }
            }
          }
        }
#endif
      }
    }
    // Pop the nearest pending node that can still hold a closer hit.
    while (true) {
      if (sp == 0) {
        if (found) {
          hit->t = best_t;
          hit->prim = best_ref;
          hit->u = best_u;
          hit->v = best_v;
        }
        return found;
      }
      --sp;
      if (stack_t[sp] < tmax) break;
    }
    node = stack_node[sp];
  }
}

TOF_HOT bool bvh_traverse(const Scene* g, float3 o, float3 d, float tmin, float tmax,
                          const bool any_hit, Hit* hit) {
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  return bvh_traverse_stack(g, o, d, tmin, tmax, any_hit, hit, stack_node, stack_t);
}

// Closest hit with tmin < t < tmax. On a hit fills *hit (t, prim reference,
// u, v) and returns true; *hit is untouched otherwise.
inline bool bvh_intersect_closest(const Scene* g, float3 o, float3 d, float tmin, float tmax,
                                  Hit* hit) {
  return bvh_traverse(g, o, d, tmin, tmax, false, hit);
}

// Any hit with tmin < t < tmax (shadow rays).
inline bool bvh_occluded(const Scene* g, float3 o, float3 d, float tmin, float tmax) {
  Hit unused;
  return bvh_traverse(g, o, d, tmin, tmax, true, &unused);
}

// --- packets ---------------------------------------------------------------
//
// BVH_PACKET (8 or 16, default 16: kernels/shared/geometry.h) coherent rays per work-item, SIMD across
// the rays (float8/float16 hold one value per ray), one shared stack
// (Wald et al. 2001, with per-entry ray masks). A node's four children are
// tested one after another, each child against all the packet's rays that
// entered the node; a child is visited when any of them enters it, children
// in the order of the packet's nearest entry. Leaf blocks: each triangle
// lane is tested against all rays at once, with the operations of
// tri_intersect4 lane by lane (the per-ray permutation by dominant axis
// chooses among the three broadcast coordinates with selects), so every
// ray's candidates are bit for bit the single-ray test's, and the
// order-independent (t, ref) rule above makes the closest hit of every ray
// identical to bvh_traverse's (tests/intersect_test.cpp and
// bench/rays_bench.cpp check it). Quadric lanes are tested ray by ray with
// quadric_intersect_range. Any hit: a ray leaves the packet when occluded, the
// packet ends when all have. Alpha cut-outs (TOF_HAS_ALPHA): each ray's
// triangle candidates pass alpha_rejects, as in bvh_traverse.
#define BVH_PK_CAT_(a, b) a##b
#define BVH_PK_CAT(a, b) BVH_PK_CAT_(a, b)
typedef BVH_PK_CAT(float, BVH_PACKET) pkf;
typedef BVH_PK_CAT(int, BVH_PACKET) pki;
typedef BVH_PK_CAT(uint, BVH_PACKET) pku;
TOF_NEXT_FLOAT_UP_FN(pk_next_up, pkf, pki, BVH_PK_CAT(as_int, BVH_PACKET), BVH_PK_CAT(as_float, BVH_PACKET))
#define pk_vload(p) BVH_PK_CAT(vload, BVH_PACKET)(0, p)
#define pk_vstore(v, p) BVH_PK_CAT(vstore, BVH_PACKET)(v, 0, p)
#if BVH_PACKET == 16
#define BVH_PK_LANEBITS \
  (int16)(1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192, 16384, 32768)
#elif BVH_PACKET == 8
#define BVH_PK_LANEBITS (int8)(1, 2, 4, 8, 16, 32, 64, 128)
#else
#error "BVH_PACKET must be 8 or 16"
#endif

TOF_HOT pkf pk_min(pkf a, pkf b) { return select(b, a, a < b); }
TOF_HOT pkf pk_max(pkf a, pkf b) { return select(b, a, a > b); }
TOF_HOT float pk_hmin(pkf v) {
#if BVH_PACKET == 16
  float8 m8 = select(v.hi, v.lo, v.lo < v.hi);
#else
  float8 m8 = v;
#endif
  float4 m4 = bvh_min4(m8.lo, m8.hi);
  float2 m2 = select(m4.hi, m4.lo, m4.lo < m4.hi);
  return bvh_minf(m2.x, m2.y);
}
TOF_HOT float pk_hmax(pkf v) {
#if BVH_PACKET == 16
  float8 m8 = select(v.hi, v.lo, v.lo > v.hi);
#else
  float8 m8 = v;
#endif
  float4 m4 = bvh_max4(m8.lo, m8.hi);
  float2 m2 = select(m4.hi, m4.lo, m4.lo > m4.hi);
  return m2.x > m2.y ? m2.x : m2.y;
}
// Mask (lanes -1/0) <-> bits. Where the target has it, one instruction that
// takes each lane's sign bit (AVX-512DQ vpmovd2m, AVX vmovmskps); elsewhere
// (GPUs, other CPUs) the OR of the lanes' bits, which LLVM does not turn
// into that instruction (on AVX-512 it became a chain of shuffles and ORs).
#if defined(__has_builtin)
#if BVH_PACKET == 16 && defined(__AVX512DQ__) && __has_builtin(__builtin_ia32_cvtd2mask512)
#define TOF_PK_BITS_SIGN(m) ((uint)(ushort)__builtin_ia32_cvtd2mask512(m))
#elif BVH_PACKET == 16 && defined(__AVX__) && __has_builtin(__builtin_ia32_movmskps256)
#define TOF_PK_BITS_SIGN(m) \
  ((uint)__builtin_ia32_movmskps256(as_float8((m).lo)) | ((uint)__builtin_ia32_movmskps256(as_float8((m).hi)) << 8))
#elif BVH_PACKET == 8 && defined(__AVX__) && __has_builtin(__builtin_ia32_movmskps256)
#define TOF_PK_BITS_SIGN(m) ((uint)__builtin_ia32_movmskps256(as_float8(m)))
#endif
#endif
TOF_HOT uint pk_bits(pki m) {
#ifdef TOF_PK_BITS_SIGN
  return TOF_PK_BITS_SIGN(m);
#else
  pki b = m & BVH_PK_LANEBITS;
#if BVH_PACKET == 16
  int8 b8 = b.lo | b.hi;
#else
  int8 b8 = b;
#endif
  int4 b4 = b8.lo | b8.hi;
  int2 b2 = b4.lo | b4.hi;
  return (uint)(b2.x | b2.y);
#endif
}
// any() and all() of a packet mask. PoCL's any() of 16 lanes is a chain of
// ORs with a branch after each (seen in its code for AVX-512), so where the
// sign bits come in one instruction they are tested instead.
#ifdef TOF_PK_BITS_SIGN
#define pk_any(m) (TOF_PK_BITS_SIGN(m) != 0u)
#define pk_all(m) (TOF_PK_BITS_SIGN(m) == (uint)((1u << BVH_PACKET) - 1u))
#else
#define pk_any(m) any(m)
#define pk_all(m) all(m)
#endif
TOF_HOT pki pk_mask(uint bits) { return ((pki)((int)bits) & BVH_PK_LANEBITS) != (pki)(0); }
TOF_HOT pkf pk_pick(pki k, pkf x, pkf y, pkf z) { return select(select(x, y, k == (pki)(1)), z, k == (pki)(2)); }

// The watertight test on packet lanes (common/tri_lanes.cl).
#define TRI_N BVH_PACKET
#define TRI_NAME tri_lanes_pk
#define TRI_ANY pk_any
#include "common/tri_lanes.cl"

// The packet's rays: components per ray, the slab set-up and the watertight
// set-up (permuted origin, shear, axis indices kx, ky, kz per ray).
typedef struct {
  pkf ox, oy, oz, dx, dy, dz, ix, iy, iz;
  pkf pox, poy, poz, sx, sy, sz;
  pki kx, ky, kz;
  pkf tmin, tmax;
} BvhPacket;

// Queue entries [j0, j0 + BVH_PACKET) of a ray queue as a packet; entries at
// or past n repeat entry j0 and are masked off. Shadow rays carry tmax in
// dir.w (with_tmax), closest-hit rays have none. Returns the valid mask.
inline uint bvh_packet_load(BvhPacket* r, __global const uint* queue, uint j0, uint n,
                            __global const float4* org, __global const float4* dir, bool with_tmax) {
  r->tmin = (pkf)(0.0f);
  r->tmax = (pkf)(INFINITY);
  uint valid = 0u;
  #pragma unroll
  for (int l = 0; l < BVH_PACKET; ++l) {
    bool in = j0 + l < n;
    uint i = queue[in ? j0 + l : j0];
    valid |= (in ? 1u : 0u) << l;
    float4 o = org[i], d = dir[i];
    r->ox[l] = o.x; r->oy[l] = o.y; r->oz[l] = o.z;
    r->dx[l] = d.x; r->dy[l] = d.y; r->dz[l] = d.z;
    if (with_tmax) r->tmax[l] = d.w;
  }
  return valid;
}

// Fills the set-up from ox..dz, tmin, tmax (as tri4_ray_setup per ray).
TOF_HOT void bvh_packet_setup(BvhPacket* p) {
  p->ix = 1.0f / select(p->dx, copysign((pkf)(1e-30f), p->dx), fabs(p->dx) < (pkf)(1e-30f));
  p->iy = 1.0f / select(p->dy, copysign((pkf)(1e-30f), p->dy), fabs(p->dy) < (pkf)(1e-30f));
  p->iz = 1.0f / select(p->dz, copysign((pkf)(1e-30f), p->dz), fabs(p->dz) < (pkf)(1e-30f));
  pkf ax = fabs(p->dx), ay = fabs(p->dy), az = fabs(p->dz);
  p->kz = select(select((pki)(2), (pki)(1), ay > az), (pki)(0), (ax > ay) & (ax > az));
  p->kx = select(p->kz + 1, (pki)(0), p->kz == (pki)(2));
  p->ky = select(p->kx + 1, (pki)(0), p->kx == (pki)(2));
  pkf pdx = pk_pick(p->kx, p->dx, p->dy, p->dz), pdy = pk_pick(p->ky, p->dx, p->dy, p->dz),
      pdz = pk_pick(p->kz, p->dx, p->dy, p->dz);
  p->sz = 1.0f / pdz;
  p->sx = pdx * p->sz;
  p->sy = pdy * p->sz;
  p->pox = pk_pick(p->kx, p->ox, p->oy, p->oz);
  p->poy = pk_pick(p->ky, p->ox, p->oy, p->oz);
  p->poz = pk_pick(p->kz, p->ox, p->oy, p->oz);
}

// One triangle (lane j of a block) against all rays: tri_intersect4's
// test (the same tri_lanes.cl), lane by lane.
TOF_HOT pki pk_tri_intersect(const BvhPacket* r, __global const float* bf, int j, pkf tmax,
                             pkf* t, pkf* b1, pkf* b2) {
  pkf X0 = (pkf)(bf[0 + j]), Y0 = (pkf)(bf[4 + j]), Z0 = (pkf)(bf[8 + j]);
  pkf X1 = (pkf)(bf[12 + j]), Y1 = (pkf)(bf[16 + j]), Z1 = (pkf)(bf[20 + j]);
  pkf X2 = (pkf)(bf[24 + j]), Y2 = (pkf)(bf[28 + j]), Z2 = (pkf)(bf[32 + j]);
  pkf a_x = pk_pick(r->kx, X0, Y0, Z0) - r->pox, a_y = pk_pick(r->ky, X0, Y0, Z0) - r->poy,
      a_z = pk_pick(r->kz, X0, Y0, Z0) - r->poz;
  pkf b_x = pk_pick(r->kx, X1, Y1, Z1) - r->pox, b_y = pk_pick(r->ky, X1, Y1, Z1) - r->poy,
      b_z = pk_pick(r->kz, X1, Y1, Z1) - r->poz;
  pkf c_x = pk_pick(r->kx, X2, Y2, Z2) - r->pox, c_y = pk_pick(r->ky, X2, Y2, Z2) - r->poy,
      c_z = pk_pick(r->kz, X2, Y2, Z2) - r->poz;
  return tri_lanes_pk(a_x, a_y, a_z, b_x, b_y, b_z, c_x, c_y, c_z, r->sx, r->sy, r->sz, r->tmin, tmax, t, b1, b2);
}

// Packet traversal. valid: the rays in use (bits). Closest: *hit_t, *hit_ref,
// *hit_u, *hit_v per ray, ref 0xFFFFFFFF and t INFINITY on a miss, and where
// hit_tri is not NULL, the hit triangle's vertices p0.xyz, p1.xyz, p2.xyz in
// hit_tri[0..8] (the leaf block's copies of the positions, the same floats;
// left as they were for rays that hit no triangle): a masked blend of the
// values the test loaded, where a lane's vertices cost 9 gathers after the
// traversal (BENCHMARKS.md, "Where the lanes kernel's time goes"). Any hit:
// returns the occluded rays as bits (the hit outputs untouched). The stack:
// BVH_STACK_SIZE entries each, the caller's (see bvh_traverse_stack); an
// entry's ray mask lives in the low 16 mantissa bits of its entry distance
// (which is compared with those bits cleared, so never above the true
// distance), and the stack is no bigger than the single-ray one.
TOF_HOT uint bvh_traverse_packet(const Scene* g, BvhPacket* r, uint valid, const bool any_hit,
                                 pkf* hit_t, pku* hit_ref, pkf* hit_u, pkf* hit_v, pkf* hit_tri,
                                 uint* stack_node, float* stack_t) {
  bvh_packet_setup(r);
  int sp = 0;
  const pkf tlimit = r->tmax;
  pkf tc = tlimit;  // per-ray cull distance
  pkf best_t = (pkf)(INFINITY), best_u = (pkf)(0.0f), best_v = (pkf)(0.0f);
  pku best_ref = (pku)(0xFFFFFFFFu);
  uint live = valid;      // any hit: rays not yet occluded
  uint occluded = 0u;
  uint node = 0u, mask = valid;
  while (true) {
    pki act = pk_mask(mask);
    if ((node & BVH4_BLOCKS_MASK) == 0u) {
      __global const float* nf = (__global const float*)(g->nodes + (node >> BVH4_CELL_SHIFT));
      float key[4];
      uint cm[4];
      for (int c = 0; c < 4; ++c) {
        pkf t0 = ((pkf)(nf[c]) - r->ox) * r->ix, t1 = ((pkf)(nf[4 + c]) - r->ox) * r->ix;
        pkf tnx = pk_min(t0, t1), tfx = pk_max(t0, t1);
        t0 = ((pkf)(nf[8 + c]) - r->oy) * r->iy;
        t1 = ((pkf)(nf[12 + c]) - r->oy) * r->iy;
        pkf tny = pk_min(t0, t1), tfy = pk_max(t0, t1);
        t0 = ((pkf)(nf[16 + c]) - r->oz) * r->iz;
        t1 = ((pkf)(nf[20 + c]) - r->oz) * r->iz;
        pkf tnz = pk_min(t0, t1), tfz = pk_max(t0, t1);
        pkf tn = pk_max(r->tmin, pk_max(tnx, pk_max(tny, tnz)));
        pkf tf = pk_min(tc, pk_min(tfx, pk_min(tfy, tfz))) * BVH_BOX_FAR_SCALE;
        pki in = (tn <= tf) & act;
        cm[c] = pk_bits(in);
        key[c] = cm[c] ? pk_hmin(select((pkf)(INFINITY), tn, in)) : -INFINITY;
      }
      uint4 m4 = (uint4)(cm[0], cm[1], cm[2], cm[3]);
      int4 entered = m4 != (uint4)(0u);
      int count = -(entered.x + entered.y + entered.z + entered.w);
      __global const uint* refs = (__global const uint*)(nf + 24);
      if (count == 1) {
        int c = entered.x ? 0 : (entered.y ? 1 : (entered.z ? 2 : 3));
        node = refs[c];
        mask = cm[c];
        continue;
      }
      if (count > 1) {
        // Keys with the masks packed in (missed lanes: -inf, mask 0).
        float4 k4 = as_float4((as_uint4((float4)(key[0], key[1], key[2], key[3])) & 0xFFFF0000u) | m4);
        uint4 ref = vload4(0, refs);
        bvh_sort4_desc(&k4, &ref);
        vstore4(k4, 0, stack_t + sp);
        vstore4(ref, 0, stack_node + sp);
        sp += count - 1;
        node = stack_node[sp];
        mask = as_uint(stack_t[sp]) & 0xFFFFu;
        continue;
      }
    } else {
      __global const float4* blk = g->nodes + (node >> BVH4_CELL_SHIFT);
      uint blocks = node & BVH4_BLOCKS_MASK;
      for (uint b = 0; b < blocks; ++b, blk += BVH4_BLOCK_CELLS) {
        __global const float* bf = (__global const float*)blk;
        __global const uint* refs = (__global const uint*)(blk + 9);
        for (int j = 0; j < 4; ++j) {
          uint ref = refs[j];
          uint kind = ref >> PRIM_KIND_SHIFT;
#ifdef TOF_HAS_TRIANGLES
          if (kind == PRIM_TRIANGLE) {
            pkf t, u, v;
            pki ok = pk_tri_intersect(r, bf, j, tc, &t, &u, &v) & act;
            if (!pk_any(ok)) continue;
#ifdef TOF_HAS_ALPHA
            // Cut-outs: a candidate the alpha texture rejects is dropped for
            // its ray, as if the triangle were absent (bvh_traverse tests
            // only the candidates that would be nearer; the test has no side
            // effects, so each ray's result is the same).
            for (uint am = pk_bits(ok); am != 0u; am &= am - 1u) {
              const int l = 31 - clz(am & (0u - am));
              if (alpha_rejects(g, ref, u[l], v[l], any_hit)) ok[l] = 0;
            }
            if (!pk_any(ok)) continue;
#endif
            if (any_hit) {
              uint hb = pk_bits(ok);
              occluded |= hb;
              live &= ~hb;
              mask &= ~hb;
              if (live == 0u) return occluded;
              act = pk_mask(mask);
              continue;
            }
            pki better = ok & ((t < best_t) | ((t == best_t) & ((pku)(ref) < best_ref)));
            best_t = select(best_t, t, better);
            best_u = select(best_u, u, better);
            best_v = select(best_v, v, better);
            best_ref = select(best_ref, (pku)(ref), BVH_PK_CAT(as_uint, BVH_PACKET)(better));
            if (hit_tri)
              for (int k = 0; k < 9; ++k) hit_tri[k] = select(hit_tri[k], (pkf)(bf[4 * k + j]), better);
            continue;
          }
#endif
#ifdef BVH_HAS_QUADRICS
          if (kind >= PRIM_SPHERE && kind <= PRIM_CYLINDER) {
            __global const Quadric* q = &g->quadrics[PRIM_INDEX(ref)];
#pragma unroll
            for (int l = 0; l < BVH_PACKET; ++l) {
              if (!((mask >> l) & 1u)) continue;
              float t, u, v;
              float3 o = (float3)(r->ox[l], r->oy[l], r->oz[l]);
              float3 d = (float3)(r->dx[l], r->dy[l], r->dz[l]);
              if (!quadric_intersect_range(q, kind, o, d, r->tmin[l], tc[l], &t, &u, &v)) continue;
              if (any_hit) {
                occluded |= 1u << l;
                live &= ~(1u << l);
                mask &= ~(1u << l);
                continue;
              }
              if (bvh_better(t, ref, best_t[l], best_ref[l])) {
                best_t[l] = t;
                best_ref[l] = ref;
                best_u[l] = u;
                best_v[l] = v;
              }
            }
            if (any_hit) {
              if (live == 0u) return occluded;
              act = pk_mask(mask);
            }
          }
#endif
        }
        if (!any_hit) {
          pki found = best_ref != (pku)(0xFFFFFFFFu);
          pkf cull = pk_min(tlimit, pk_next_up(best_t * 1.000002f));
          tc = select(tc, cull, found);
        }
      }
    }
    // Pop the nearest pending node that some ray can still use.
    while (true) {
      if (sp == 0) {
        if (!any_hit) {
          *hit_t = best_t;
          *hit_ref = best_ref;
          *hit_u = best_u;
          *hit_v = best_v;
        }
        return occluded;
      }
      --sp;
      uint packed = as_uint(stack_t[sp]);
      mask = packed & live & 0xFFFFu;
      if (mask == 0u) continue;
      if (any_hit) break;
      if (as_float(packed & 0xFFFF0000u) < pk_hmax(select((pkf)(-INFINITY), tc, pk_mask(mask)))) break;
    }
    node = stack_node[sp];
  }
}

// World-space surface point and unit geometric normal of a hit found with
// origin o and direction d. Triangles: the point is the barycentric blend of
// the vertices (accurate enough for offset_ray_origin), the normal is
// cross(p1 - p0, p2 - p0) (the winding's side; flip by SurfaceInfo as needed).
// Quadrics: see quadric_surface.
inline void bvh_hit_surface(const Scene* g, float3 o, float3 d, const Hit* hit, float3* p,
                            float3* n_geometric, float3* p_err) {
  uint kind = PRIM_KIND(hit->prim);
  uint index = PRIM_INDEX(hit->prim);
#ifdef TOF_HAS_TRIANGLES
  if (kind == PRIM_TRIANGLE) {
    TriIndex ti = g->tris[index];
    float3 p0 = g->positions[ti.v[0]].xyz, p1 = g->positions[ti.v[1]].xyz,
           p2 = g->positions[ti.v[2]].xyz;
    float b0 = 1.0f - hit->u - hit->v;
    tri_point_1(b0, hit->u, hit->v, p0, p1, p2, p, p_err);
    *n_geometric = normalize(cross(p1 - p0, p2 - p0));
    return;
  }
#endif
#ifdef BVH_HAS_QUADRICS
  quadric_surface(&g->quadrics[index], kind, o, d, hit->t, p, n_geometric, p_err);
#else
  *p = o + hit->t * d;
  *p_err = TOF_GAMMA(3) * (fabs(o) + fabs(hit->t * d));
  *n_geometric = -normalize(d);
#endif
}

#endif
