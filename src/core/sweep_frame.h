// Maps one azimuth onto a canonical sweep frame in which every ray steps +1 along
// the major index `a` and +s (0 <= s <= 1) along the minor index `b`.
//
// Grid convention: row 0 is north, the last column is east; azimuth is clockwise
// from north in radians. World x points east, world y points north.
#pragma once

#include <math.h>
#include <stdint.h>

#include "hd.h"

HFAO_CORE_BEGIN

// Whether a sweep's code is for a flat field or a sphere's (SweepFrame::curvature),
// chosen per direction on the CPU and per call on the GPU: the sphere's operations
// with a curvature of 0 (the flat answer, bit for bit) cost a flat sweep 8-10 % on
// the CPU under a radius, and spills on the GPU (0 -> 4 bytes unlimited, 4 -> 56
// windowed).
enum class Surface { kFlat, kSphere };

constexpr bool on_sphere(Surface s) { return s == Surface::kSphere; }

struct SweepFrame {
    Index n_major = 0;         // number of texels along a
    Index n_minor = 0;         // number of texels along b
    Index origin = 0;          // element offset of texel (a=0, b=0) in the row-major field
    Index stride_major = 0;    // element step for a += 1 (may be negative)
    Index stride_minor = 0;    // element step for b += 1 (may be negative)
    double slope = 0.0;        // s: minor texels advanced per major step, in [0, 1]
    double step_length = 0.0;  // world distance of one major step along the ray (map units)
    double east = 0.0;         // world unit direction of the ray, east component
    double north = 0.0;        // world unit direction of the ray, north component
    bool major_is_col = true;  // a runs along columns (else along rows)
    bool flip_major = false;   // a = n_major-1-index
    bool flip_minor = false;   // b = n_minor-1-index
    // Lines are those of a larger grid's sweep when this field is part of one (a
    // tile with its halo, a padded field): there, canonical column a is a + anchor,
    // and line k is line k + floor(s * anchor). 0 for a field swept on its own.
    Index anchor = 0;
    Index anchor_lines = 0;  // floor(s * anchor)
    // The Earth's curvature (bend_frame): a sample d major steps along a ray lies
    // curvature * d^2 lower. The hulls hold each sample of column a less drop(a),
    // the fall from canonical column bend_centre (the larger grid's middle, so that
    // every tile of it holds the same values, and the smallest); a texel of column
    // P queries them from drop(P) lower and adds tilt(P) to the slope it finds:
    // exact, as the fall from P, c (p - P)^2, is c (p - m)^2 less c (P - m)^2 and
    // less 2 c (P - m) (p - P).
    float curvature = 0.0f;  // height units per major step squared; 0: flat
    float bend_centre = 0.0f;
    // The canonical texels whose outputs are wanted: a in [out_a_lo, out_a_hi], b in
    // [out_b_lo, out_b_hi]; all of them (make_sweep_frame) or a window of them
    // (restrict_outputs).
    Index out_a_lo = 0, out_a_hi = -1, out_b_lo = 0, out_b_hi = -1;

    // The same frame over the transposed copy of the field (element (row, col) at
    // col * rows + row), where a major-is-column frame finds its minor axis contiguous.
    HFAO_HD SweepFrame over_transposed(Index rows, Index cols) const {
        SweepFrame t = *this;
        const Index step_row = 1, step_col = rows;
        const Index step_major = major_is_col ? step_col : step_row;
        const Index step_minor = major_is_col ? step_row : step_col;
        t.stride_major = flip_major ? -step_major : step_major;
        t.stride_minor = flip_minor ? -step_minor : step_minor;
        t.origin = (flip_major ? (n_major - 1) * step_major : 0) +
                   (flip_minor ? (n_minor - 1) * step_minor : 0);
        (void)cols;
        return t;
    }

    // Where line 0 crosses column 0, in [0, 1): non-zero only for anchored frames.
    HFAO_HD double phase() const {
        return slope * static_cast<double>(anchor) - static_cast<double>(anchor_lines);
    }

    HFAO_HD float drop(Index a) const {
        const float m = from_bend_centre(a);
        return curvature * m * m;
    }
    HFAO_HD float tilt(Index a) const { return 2.0f * curvature * from_bend_centre(a); }
    // Columns from bend_centre to column a, canonical (the same in every tile).
    HFAO_HD float from_bend_centre(Index a) const {
        return static_cast<float>(a + anchor) - bend_centre;
    }

    HFAO_HD Index offset(Index a, Index b) const {
        return origin + a * stride_major + b * stride_minor;
    }
    // Row and column of canonical texel (a, b).
    HFAO_HD void to_grid(Index a, Index b, Index* row, Index* col) const {
        const Index ia = flip_major ? n_major - 1 - a : a;
        const Index ib = flip_minor ? n_minor - 1 - b : b;
        *col = major_is_col ? ia : ib;
        *row = major_is_col ? ib : ia;
    }
};

// Places frame f in a larger grid: this field's first row/column lie at
// (row_offset, col_offset) there, and that grid has total_rows x total_cols texels.
HFAO_HD void place_frame(SweepFrame* f, Index row_offset, Index col_offset, Index total_rows,
                         Index total_cols) {
    const Index offset = f->major_is_col ? col_offset : row_offset;
    const Index total = f->major_is_col ? total_cols : total_rows;
    // The larger grid's canonical a runs from its own far corner when flipped.
    f->anchor = f->flip_major ? total - f->n_major - offset : offset;
    f->anchor_lines = static_cast<Index>(floor(f->slope * static_cast<double>(f->anchor)));
    f->bend_centre = 0.5f * static_cast<float>(total - 1);
}

// Bends frame f over a sphere of radius `earth_radius` (map units; infinity: flat).
HFAO_HD void bend_frame(SweepFrame* f, double earth_radius) {
    f->curvature = static_cast<float>(f->step_length * f->step_length / (2.0 * earth_radius));
}

// Restricts frame f's outputs to rows row .. row+rows-1, columns col .. col+cols-1
// (inside the field).
HFAO_HD void restrict_outputs(SweepFrame* f, Index row, Index col, Index rows, Index cols) {
    const Index major_lo = f->major_is_col ? col : row;
    const Index major_hi = major_lo + (f->major_is_col ? cols : rows) - 1;
    const Index minor_lo = f->major_is_col ? row : col;
    const Index minor_hi = minor_lo + (f->major_is_col ? rows : cols) - 1;
    f->out_a_lo = f->flip_major ? f->n_major - 1 - major_hi : major_lo;
    f->out_a_hi = f->flip_major ? f->n_major - 1 - major_lo : major_hi;
    f->out_b_lo = f->flip_minor ? f->n_minor - 1 - minor_hi : minor_lo;
    f->out_b_hi = f->flip_minor ? f->n_minor - 1 - minor_lo : minor_hi;
}

// Directions within this of an axis or a diagonal are snapped onto it, so that
// rays along the grid do not drift off it by rounding (and leave the grid early).
constexpr double kAxisSnap = 1e-12;

HFAO_HD SweepFrame make_sweep_frame(double azimuth, Index rows, Index cols, double dx, double dy) {
    SweepFrame f;
    double east = sin(azimuth);
    double north = cos(azimuth);
    if (fabs(east) < kAxisSnap) east = 0.0;
    if (fabs(north) < kAxisSnap) north = 0.0;
    f.east = east;
    f.north = north;
    // Texels advanced per unit of world distance; rows grow southwards.
    const double dcol = east / dx;
    const double drow = -north / dy;
    f.major_is_col = fabs(dcol) >= fabs(drow);
    const double dmajor = f.major_is_col ? dcol : drow;
    const double dminor = f.major_is_col ? drow : dcol;
    f.n_major = f.major_is_col ? cols : rows;
    f.n_minor = f.major_is_col ? rows : cols;
    f.out_a_hi = f.n_major - 1;
    f.out_b_hi = f.n_minor - 1;
    const Index step_major = f.major_is_col ? 1 : cols;
    const Index step_minor = f.major_is_col ? cols : 1;
    f.flip_major = dmajor < 0;
    f.flip_minor = dminor < 0;
    f.stride_major = f.flip_major ? -step_major : step_major;
    f.stride_minor = f.flip_minor ? -step_minor : step_minor;
    f.origin = (f.flip_major ? (f.n_major - 1) * step_major : 0) +
               (f.flip_minor ? (f.n_minor - 1) * step_minor : 0);
    double s = fabs(dminor) / fabs(dmajor);
    if (s > 1.0 - kAxisSnap) s = 1.0;
    f.slope = s;
    f.step_length = 1.0 / fabs(dmajor);
    return f;
}

HFAO_CORE_END
