// Alpha cut-outs on triangle meshes (compiled in by TOF_HAS_ALPHA): the test
// the traversal (kernels/common/bvh.cl) runs on each candidate triangle hit.
//
// pbrt-v2 Triangle::Intersect / IntersectP and pbrt-v3 Triangle::Intersect
// reject a hit where the mesh's "alpha" float texture evaluates to exactly 0;
// pbrt-v3's IntersectP (shadow rays) also rejects where "shadowalpha" is 0.
// The texture sees what pbrt's local SurfaceInteraction holds: the hit point
// (barycentric blend of the vertices, recentred world) and the mesh's
// interpolated (u, v) (default (0,0), (1,0), (1,1)); no derivatives (nothing
// but bump mapping reads them). Values in between 0 and 1 do not thin the
// surface: pbrt has no stochastic alpha.
//
// Included unconditionally by the intersect stages (the host's include
// expansion takes each file once, whatever the #if around it); the body is
// compiled only with TOF_HAS_ALPHA.
#ifndef TOF_ALPHA_CL
#define TOF_ALPHA_CL
#include "common/bvh.cl"
#include "common/texture_eval.cl"
#ifdef TOF_HAS_ALPHA

inline bool alpha_zero(const Scene* g, int root, const TexSurface* s) {
  return tex_eval_float(g, (uint)root, s) == 0.0f;
}

bool alpha_rejects(const Scene* g, uint ref, float b1, float b2, bool shadow) {
  if (PRIM_KIND(ref) != PRIM_TRIANGLE) return false;
  TriIndex t = g->tris[PRIM_INDEX(ref)];
  SurfaceInfo sf = g->surfaces[t.surface];
  bool test_alpha = (sf.flags & SURF_ALPHA) != 0u;
  bool test_shadow = shadow && (sf.flags & SURF_SHADOW_ALPHA) != 0u;
  if (!test_alpha && !test_shadow) return false;
  TexSurface s;
  float b0 = 1.0f - b1 - b2;
  s.p = b0 * g->positions[t.v[0]].xyz + b1 * g->positions[t.v[1]].xyz + b2 * g->positions[t.v[2]].xyz;
  float2 uv0 = (float2)(0.0f, 0.0f), uv1 = (float2)(1.0f, 0.0f), uv2 = (float2)(1.0f, 1.0f);
  if (sf.flags & SURF_HAS_UV) {
    uv0 = g->uvs[t.v[0]];
    uv1 = g->uvs[t.v[1]];
    uv2 = g->uvs[t.v[2]];
  }
  float2 uv = b0 * uv0 + b1 * uv1 + b2 * uv2;
  s.u = uv.x;
  s.v = uv.y;
  s.dpdu = s.dpdv = s.dndu = s.dndv = (float3)(0.0f);
  int alpha_root = sf.alpha, shadow_root = sf.alpha;
  if ((sf.flags & SURF_ALPHA) && (sf.flags & SURF_SHADOW_ALPHA)) {
    alpha_root = g->tex_nodes[sf.alpha].child[0];
    shadow_root = g->tex_nodes[sf.alpha].child[1];
  }
  if (test_alpha && alpha_zero(g, alpha_root, &s)) return true;
  return test_shadow && alpha_zero(g, shadow_root, &s);
}
#endif
#endif
