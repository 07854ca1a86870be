// Textures as the kernels see them (host: host/flatten/flatten_textures.cpp,
// device: kernels/common/texture.cl). Every texture-valued material parameter
// is a small tree of TexNodes stored in post-order: a node's subtree is the
// contiguous range [first, self], so the device evaluates it front to back
// into a private stack without recursion. Shared subtrees are duplicated.
// Values are TOF_NBANDS band values; float textures fill every band alike.
#ifndef TOF_TEXTURE_TYPES_H
#define TOF_TEXTURE_TYPES_H
#include "shared/compat.h"

// Node types (pbrt-v2 texture classes).
#define TEX_CONST 0u      // spectra[data ..]
#define TEX_SCALE 1u      // child0 * child1
#define TEX_MIX 2u        // (1 - a) child0 + a child1, a = child2 (float)
#define TEX_BILERP 3u     // children v00 v01 v10 v11 at (s, t)
#define TEX_CHECKER2D 4u  // child0 where floor(s) + floor(t) is even, else child1
#define TEX_CHECKER3D 5u  // the same with floor(x) + floor(y) + floor(z)
#define TEX_IMAGE 6u      // bilinear texels at tex_data[data ..], width x height
#define TEX_UV 7u         // RGB (frac s, frac t, 0)
#define TEX_DOTS 8u       // child0 inside a dot, child1 outside
#define TEX_FBM 9u        // p[0] omega, p[1] octaves
#define TEX_WRINKLED 10u  // turbulence: p[0] omega, p[1] octaves
#define TEX_WINDY 11u
#define TEX_MARBLE 12u    // p: omega, octaves, scale, variation; 9 colours at spectra[data ..]
#define TEX_PAIR 13u      // two roots held together (SurfaceInfo.alpha): not a value, evaluates to 0

// Mappings: 2D (s, t) for the 2D textures, a point for the 3D ones.
#define TMAP_UV 0u           // map: su sv du dv
#define TMAP_SPHERICAL 1u    // xform: world -> texture
#define TMAP_CYLINDRICAL 2u  // xform: world -> texture
#define TMAP_PLANAR 3u       // map: vs.xyz ds vt.xyz dt (world space, as pbrt)
#define TMAP_3D 4u           // xform applied to the world point

#define TEXF_FLOAT 1u       // scalar texture (imagemap: one channel per texel)
#define TEXF_WRAP_BLACK 2u  // imagemap wrap modes; neither bit: repeat
#define TEXF_WRAP_CLAMP 4u

typedef struct TOF_ALIGN(16) {
  tof_uint type, first, mapping, flags;
  tof_int child[4];  // node indices, -1 unused
  float map[8];
  float xform[12];   // row-major 3x4, from the recentred world
  float p[4];
  tof_uint data;     // TEX_IMAGE: offset into tex_data; TEX_CONST, TEX_MARBLE: into spectra
  tof_uint width, height;
  tof_uint basis;    // spectra offset of the RGB upsampling block (shared/rgb_spectrum.h)
} TexNode;
#define TOF_LAYOUT_TexNode(S, F)                                                          \
  S(TexNode, 144) F(TexNode, type, 0) F(TexNode, first, 4) F(TexNode, mapping, 8)         \
  F(TexNode, flags, 12) F(TexNode, child, 16) F(TexNode, map, 32) F(TexNode, xform, 64)   \
  F(TexNode, p, 112) F(TexNode, data, 128) F(TexNode, width, 132) F(TexNode, height, 136) \
  F(TexNode, basis, 140)
TOF_CHECK_LAYOUT(TexNode)

// Texture-valued parameters of one material (parallel to the materials
// array): the root node per slot, -1 where the Material's folded value holds.
#define MT_KD 0
#define MT_KS 1
#define MT_KR 2
#define MT_KT 3
#define MT_SIGMA 4
#define MT_ROUGH 5
#define MT_UROUGH 6
#define MT_VROUGH 7
#define MT_ETA 8
#define MT_OPACITY 9
#define MT_BUMP 10
#define MT_AMOUNT 11
#define MT_SLOTS 12
#define MATF_TEXTURED 1u  // some slot holds a texture
#define MATF_MIX 2u       // mix material: mix[0] with weight amount, mix[1] with 1 - amount
#define TOF_MIX_DEPTH 8   // nested mix materials followed at most
typedef struct TOF_ALIGN(16) {
  tof_int tex[MT_SLOTS];
  tof_uint mix[2];
  tof_uint flags;
  tof_uint pad;
} MatTex;
#define TOF_LAYOUT_MatTex(S, F)                                                              \
  S(MatTex, 64) F(MatTex, tex, 0) F(MatTex, mix, 48) F(MatTex, flags, 56) F(MatTex, pad, 60)
TOF_CHECK_LAYOUT(MatTex)

// Ken Perlin's permutation table as pbrt-v2 (core/texture.cpp) uses it; the
// tests build their reference noise from the same table.
#define TOF_NOISE_PERM                                                                            \
  151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30, 69,    \
      142, 8, 99, 37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94, 252,   \
      219, 203, 117, 35, 11, 32, 57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168,  \
      68, 175, 74, 165, 71, 134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122, 60, 211, \
      133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244, 102, 143, 54, 65, 25, 63, 161, 1, 216,    \
      80, 73, 209, 76, 132, 187, 208, 89, 18, 169, 200, 196, 135, 130, 116, 188, 159, 86, 164,    \
      100, 109, 198, 173, 186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126, 255, \
      82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213, 119,  \
      248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43, 172, 9, 129, 22, 39, 253, 19,   \
      98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104, 218, 246, 97, 228, 251, 34, 242, 193,  \
      238, 210, 144, 12, 191, 179, 162, 241, 81, 51, 145, 235, 249, 14, 239, 107, 49, 192, 214,   \
      31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254, 138, 236,    \
      205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180
#endif
