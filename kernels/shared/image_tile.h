// One tile of the image film, shared by the host (host/render/image_tiles.h
// plans the tiles) and image_accumulate (kernels/reduce/film_accumulate.cl).
// A tile traces the samples of its interior pixels plus a halo of
// halo_x / halo_y pixels on each side (clipped to the film) and gathers only
// its interior: every interior pixel finds all the samples its filter reaches
// among the traced pixels, whatever the tiling.
#ifndef TOF_IMAGE_TILE_H
#define TOF_IMAGE_TILE_H
#include "shared/compat.h"

typedef struct TOF_ALIGN(16) {
  // Interior: the pixels [x0, x0 + w) x [y0, y0 + h) this tile gathers, one
  // work-item each in raster order; its accumulators in that order.
  tof_int x0, y0, w, h;
  // Traced: [tx0, tx0 + tw) x [ty0, ty0 + th), the batch's pixel list in
  // raster order (path i of a batch is traced pixel i / spp_batch).
  tof_int tx0, ty0, tw, th;
  // Pixels each side a sample can reach from: ceil(filter width - 0.5).
  tof_int halo_x, halo_y;
  tof_int pad[2];
} ImageTile;
#define TOF_LAYOUT_ImageTile(S, F)                                                        \
  S(ImageTile, 48) F(ImageTile, x0, 0) F(ImageTile, y0, 4) F(ImageTile, w, 8) F(ImageTile, h, 12) \
  F(ImageTile, tx0, 16) F(ImageTile, ty0, 20) F(ImageTile, tw, 24) F(ImageTile, th, 28)            \
  F(ImageTile, halo_x, 32) F(ImageTile, halo_y, 36) F(ImageTile, pad, 40)
TOF_CHECK_LAYOUT(ImageTile)

#endif
