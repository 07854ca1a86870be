// Camera "nlos" (host/flatten/flatten_nlos.cpp, kernels/common/nlos.cl): the
// capture's tables in light_data, at the header the scene's one light, the
// laser (LIGHT_NLOS), points to with Light.data. All positions are in the
// recentred world (metres); indices are stored as floats (exact below 2^24).
//
// Header (NLOS_HEADER floats):
//   NLOS_SCAN        0 confocal, 1 single, 2 exhaustive
//   NLOS_SX, NLOS_SY the sensor grid (film xresolution, yresolution)
//   NLOS_LX, NLOS_LY the laser grid (1 x 1 for single; the sensor grid for confocal)
//   NLOS_SENSORS     offset (from the header) of the sensor table: per grid point s = i + SX j,
//                    NLOS_SENSOR_FLOATS floats: the first ray's origin xyz, the path length it
//                    starts with (minus its own length; plus the point -> sensor leg with
//                    devicelegs), its unit direction xyz (towards the wall point), 0
//   NLOS_SPOTS       offset of the spot table: per laser grid point l = i + LX j,
//                    NLOS_SPOT_FLOATS floats: the spot xyz, the hit's t; a ray origin xyz and the
//                    hit's primitive (uint bits) whose hit is the spot; the unit direction
//                    towards the laser xyz, the hit's u; its v, the laser -> spot leg (devicelegs,
//                    else 0), 0, 0
//   NLOS_HIDDEN_N    triangles of the hidden geometry (every triangle off the relay wall's planes)
//   NLOS_HIDDEN_CDF  offset of their area CDF (NLOS_HIDDEN_N floats, the last exactly 1),
//                    followed by their primitive references (uint bits, increasing)
//   NLOS_HIDDEN_AREA their total area (m^2)
//   NLOS_SURF_HIDDEN offset of one float per SurfaceInfo: 1 where its triangles are hidden geometry,
//                    0 where none is (the relay wall), 2 where some are (look them up in the list)
//   NLOS_ALPHA       the share of a pixel's samples whose first bounce samples the hidden
//                    geometry by area, in 1024ths (0..1024; 0 without hidden triangles)
//   NLOS_EPS         a spot closer to a vertex than this is the vertex itself (not connected)
#ifndef TOF_NLOS_H
#define TOF_NLOS_H

#define LIGHT_NLOS 7u

#define NLOS_SCAN 0
#define NLOS_SX 1
#define NLOS_SY 2
#define NLOS_LX 3
#define NLOS_LY 4
#define NLOS_SENSORS 5
#define NLOS_SPOTS 6
#define NLOS_HIDDEN_N 7
#define NLOS_HIDDEN_CDF 8
#define NLOS_HIDDEN_AREA 9
#define NLOS_SURF_HIDDEN 10
#define NLOS_ALPHA 11
#define NLOS_EPS 12
#define NLOS_HEADER 16

#define NLOS_SENSOR_FLOATS 8
#define NLOS_SPOT_FLOATS 16

#define NLOS_SCAN_CONFOCAL 0
#define NLOS_SCAN_SINGLE 1
#define NLOS_SCAN_EXHAUSTIVE 2

#endif
