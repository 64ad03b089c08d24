/* Compiled inner loops of the sphere tests; called through ctypes by ease_of_reach/arm/kernels.py,
 * which documents them and holds their NumPy twins. Every array is C-contiguous float64 (masks:
 * uint8, sphere joints: int64). Lengths are metres, angles radians.
 *
 * This file is also a (method-less) Python extension module, only so that setuptools builds it as
 * one; nothing is called through the Python C API. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

/* Sphere centres out (N, S, 3), base frame, of configurations q (N, dof): the product of
 * exponentials of SphereCover.joint_placements (joint j turns about axes[j] through points[j];
 * oMi0 (dof + 1, 4, 4) are the joint placements at q = 0), then each sphere's centre (scentre (S, 3),
 * in its joint's frame) placed by its joint sjoint[s]. M holds (dof + 1) 3 x 4 placements. */
/* The joint placements M (dof + 1 rows of 3 x 4) of one configuration qn (dof,). */
static void joint_placements(const double *qn, int64_t dof, const double *axes, const double *points,
                             const double *oMi0, double M[][12]) {
    double G[12], T[12], R[9];
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 4; b++) {
            M[0][a * 4 + b] = oMi0[a * 4 + b];
            G[a * 4 + b] = (a == b) ? 1.0 : 0.0;
        }
    for (int64_t j = 0; j < dof; j++) {
        const double wx = axes[3 * j], wy = axes[3 * j + 1], wz = axes[3 * j + 2];
        const double th = qn[j];
        const double s = sin(th), v = 1.0 - cos(th);
        /* Rodrigues: I + s K + (1 - c) K^2, K the skew matrix of w (as rotation.rotations) */
        R[0] = 1.0 + v * (-wz * wz - wy * wy);
        R[1] = -s * wz + v * (wx * wy);
        R[2] = s * wy + v * (wx * wz);
        R[3] = s * wz + v * (wx * wy);
        R[4] = 1.0 + v * (-wz * wz - wx * wx);
        R[5] = -s * wx + v * (wy * wz);
        R[6] = -s * wy + v * (wx * wz);
        R[7] = s * wx + v * (wy * wz);
        R[8] = 1.0 + v * (-wy * wy - wx * wx);
        const double px = points[3 * j], py = points[3 * j + 1], pz = points[3 * j + 2];
        const double t0 = px - (R[0] * px + R[1] * py + R[2] * pz);
        const double t1 = py - (R[3] * px + R[4] * py + R[5] * pz);
        const double t2 = pz - (R[6] * px + R[7] * py + R[8] * pz);
        for (int a = 0; a < 3; a++) { /* G <- G [R t] */
            const double g0 = G[a * 4], g1 = G[a * 4 + 1], g2 = G[a * 4 + 2];
            T[a * 4 + 0] = g0 * R[0] + g1 * R[3] + g2 * R[6];
            T[a * 4 + 1] = g0 * R[1] + g1 * R[4] + g2 * R[7];
            T[a * 4 + 2] = g0 * R[2] + g1 * R[5] + g2 * R[8];
            T[a * 4 + 3] = g0 * t0 + g1 * t1 + g2 * t2 + G[a * 4 + 3];
        }
        for (int i = 0; i < 12; i++) G[i] = T[i];
        const double *P = oMi0 + 16 * (j + 1); /* M[j + 1] = G oMi0[j + 1] */
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 4; b++) {
                double acc = G[a * 4] * P[b] + G[a * 4 + 1] * P[4 + b] + G[a * 4 + 2] * P[8 + b];
                if (b == 3) acc += G[a * 4 + 3];
                M[j + 1][a * 4 + b] = acc;
            }
    }
}

/* Sphere k's centre o (3,) from the joint placements M. */
static inline void sphere_centre(double M[][12], const int64_t *sjoint, const double *scentre, int64_t k, double *o) {
    const double *J = M[sjoint[k]];
    const double cx = scentre[3 * k], cy = scentre[3 * k + 1], cz = scentre[3 * k + 2];
    for (int a = 0; a < 3; a++) o[a] = J[a * 4] * cx + J[a * 4 + 1] * cy + J[a * 4 + 2] * cz + J[a * 4 + 3];
}

void ers_sphere_centres(const double *q, int64_t N, int64_t dof, const double *axes, const double *points,
                        const double *oMi0, const int64_t *sjoint, const double *scentre, int64_t S,
                        double *out) {
    double M[64][12];
    if (dof + 1 > 64) return;
    for (int64_t n = 0; n < N; n++) {
        joint_placements(q + n * dof, dof, axes, points, oMi0, M);
        for (int64_t k = 0; k < S; k++) sphere_centre(M, sjoint, scentre, k, out + (n * S + k) * 3);
    }
}

static inline double box_distance(const double *c, const double *Rb, const double *p, const double *h) {
    const double dx = c[0] - p[0], dy = c[1] - p[1], dz = c[2] - p[2];
    double acc = 0.0;
    for (int i = 0; i < 3; i++) {
        const double li = fabs(dx * Rb[i] + dy * Rb[3 + i] + dz * Rb[6 + i]) - h[i];
        if (li > 0.0) acc += li * li;
    }
    return sqrt(acc);
}

static inline double cylinder_distance(const double *c, const double *p, double rad, double half) {
    double dr = hypot(c[0] - p[0], c[1] - p[1]) - rad;
    double dz = fabs(c[2] - p[2]) - half;
    if (dr < 0.0) dr = 0.0;
    if (dz < 0.0) dz = 0.0;
    return hypot(dr, dz);
}

/* A convex polytope obstacle (kind 2), packed into the obstacle's `half` array (kernels.polytope_half):
 * P[0] its vertex count nv, P[1] its vertex graph's entry count, P[2..5) the centre and P[5] the radius
 * of a sphere holding it, P[6 .. 6 + 3 nv) its vertices (obstacle frame), then the graph's offsets
 * (nv + 1, into the entries) and entries (vertex indices), all as doubles (exact below 2^53). */
#define POLY_V(P) ((P) + 6)
#define POLY_OFF(P) ((P) + 6 + 3 * (int64_t)(P)[0])
#define POLY_NBR(P) ((P) + 6 + 3 * (int64_t)(P)[0] + (int64_t)(P)[0] + 1)

/* The vertex of polytope P with the largest w . v (w in its frame), climbing its vertex graph from
 * *start (updated): a local maximum of a linear function on a convex polytope's vertices is its maximum. */
static int64_t poly_climb(const double *P, const double *w, int64_t *start) {
    const double *V = POLY_V(P), *off = POLY_OFF(P), *nbr = POLY_NBR(P);
    int64_t bi = *start;
    double best = w[0] * V[3 * bi] + w[1] * V[3 * bi + 1] + w[2] * V[3 * bi + 2];
    for (;;) {
        int64_t next = -1;
        const int64_t a = (int64_t)off[bi], b = (int64_t)off[bi + 1];
        for (int64_t k = a; k < b; k++) {
            const int64_t v = (int64_t)nbr[k];
            const double s = w[0] * V[3 * v] + w[1] * V[3 * v + 1] + w[2] * V[3 * v + 2];
            if (s > best) {
                best = s;
                next = v;
            }
        }
        if (next < 0) break;
        bi = next;
    }
    *start = bi;
    return bi;
}

/* A lower bound of point c's distance to polytope P placed at (Ro, po) (0 where it may be inside): its
 * distance to the sphere that holds the polytope. */
static inline double poly_distance_lb(const double *c, const double *Ro, const double *po, const double *P) {
    double w[3];
    for (int a = 0; a < 3; a++) w[a] = po[a] + Ro[3 * a] * P[2] + Ro[3 * a + 1] * P[3] + Ro[3 * a + 2] * P[4];
    const double d = sqrt((c[0] - w[0]) * (c[0] - w[0]) + (c[1] - w[1]) * (c[1] - w[1]) + (c[2] - w[2]) * (c[2] - w[2])) - P[5];
    return d > 0.0 ? d : 0.0;
}

#define MAX_GROUPS 256
#define MAX_SPHERES 1024

/* The sphere centres of one configuration: given (C, (S, 3)), or computed on demand from its joint
 * placements M (each once: have[k]). */
typedef struct {
    const double *C;
    double (*M)[12];
    const int64_t *sjoint;
    const double *scentre;
    double *buf;
    uint8_t *have;
    const double *off; /* added to a computed centre (NULL: none) */
} Centres;

/* Inlined into each caller with ``lazy`` a constant, so that each gets its own loop (measured: a shared
 * one with a run-time test cost the two-pass kernels 10-20 %). */
#define ALWAYS_INLINE static inline __attribute__((always_inline))

ALWAYS_INLINE const double *centre_of(Centres *cs, int64_t k, const int lazy) {
    if (!lazy) return cs->C + 3 * k;
    if (!cs->have[k]) {
        double *o = cs->buf + 3 * k;
        sphere_centre(cs->M, cs->sjoint, cs->scentre, k, o);
        if (cs->off) {
            o[0] += cs->off[0];
            o[1] += cs->off[1];
            o[2] += cs->off[2];
        }
        cs->have[k] = 1;
    }
    return cs->buf + 3 * k;
}

/* Each group's bounding-sphere radius Rg (G,) about its reference centre, at radii r (S,). */
static void group_radii(const double *r, const int64_t *groups, int64_t G, const double *dref, double *Rg) {
    for (int64_t g = 0; g < G; g++) {
        double m = 0.0;
        for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++)
            if (dref[k] + r[k] > m) m = dref[k] + r[k];
        Rg[g] = m;
    }
}

/* Whether some sphere (radii r (S,), group radii Rg) is strictly closer than its radius to some box or
 * cylinder (arguments of ers_spheres_hit_primitives); stops at the first hit. */
ALWAYS_INLINE int env_hit(Centres *cs, const double *r, const double *Rg, int64_t S, const int64_t *groups, int64_t G,
                          const double *bR, const double *bp, const double *bh, const uint8_t *bmask, int64_t B,
                          const double *cp, const double *crad, const double *chalf, const uint8_t *cmask, int64_t Cn,
                          const int lazy) {
    for (int64_t b = 0; b < B; b++) {
        const double *Rb = bR + 9 * b, *pb = bp + 3 * b, *hb = bh + 3 * b;
        for (int64_t g = 0; g < G; g++) {
            const int64_t ref = groups[3 * g + 2];
            if (!bmask[b * S + ref]) continue;
            if (!(box_distance(centre_of(cs, ref, lazy), Rb, pb, hb) < Rg[g])) continue;
            for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++)
                if (bmask[b * S + k] && box_distance(centre_of(cs, k, lazy), Rb, pb, hb) < r[k]) return 1;
        }
    }
    for (int64_t e = 0; e < Cn; e++) {
        for (int64_t g = 0; g < G; g++) {
            const int64_t ref = groups[3 * g + 2];
            if (!cmask[e * S + ref]) continue;
            if (!(cylinder_distance(centre_of(cs, ref, lazy), cp + 3 * e, crad[e], chalf[e]) < Rg[g])) continue;
            for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++)
                if (cmask[e * S + k] && cylinder_distance(centre_of(cs, k, lazy), cp + 3 * e, crad[e], chalf[e]) < r[k])
                    return 1;
        }
    }
    return 0;
}

/* Whether point c may be closer than R (>= 0) to a box (Rb, p, h) or an upright cylinder: box_distance(c) < R
 * or cylinder_distance(c) < R, tested on squares without a square root, with a relative 1e-12 of slack
 * on R^2 so that every point those say is closer is closer here too (rounding moves them by far less);
 * a conservative prefilter, whose extra "closer" only sends a configuration on to the exact tests. */
static inline int box_within(const double *c, const double *Rb, const double *p, const double *h, double R) {
    const double dx = c[0] - p[0], dy = c[1] - p[1], dz = c[2] - p[2];
    double acc = 0.0;
    for (int i = 0; i < 3; i++) {
        const double li = fabs(dx * Rb[i] + dy * Rb[3 + i] + dz * Rb[6 + i]) - h[i];
        if (li > 0.0) acc += li * li;
    }
    return acc < R * R * (1.0 + 1e-12);
}

static inline int cylinder_within(const double *c, const double *p, double rad, double half, double R) {
    const double ex = c[0] - p[0], ey = c[1] - p[1];
    double dz = fabs(c[2] - p[2]) - half;
    if (dz < 0.0) dz = 0.0;
    if (dz * dz >= R * R * (1.0 + 1e-12)) return 0; /* the height alone keeps it apart */
    double dr = sqrt(ex * ex + ey * ey) - rad;
    if (dr < 0.0) dr = 0.0;
    return dr * dr + dz * dz < R * R * (1.0 + 1e-12);
}

/* Which groups touched[g] (G,) have a sphere strictly closer than its radius to some box or cylinder
 * (the tests of env_hit on squares, box_within and cylinder_within, every group tested); returns how many. */
ALWAYS_INLINE int64_t env_groups(Centres *cs, const double *r, const double *Rg, int64_t S, const int64_t *groups,
                                 int64_t G, const double *bR, const double *bp, const double *bh, const uint8_t *bmask,
                                 int64_t B, const double *cp, const double *crad, const double *chalf,
                                 const uint8_t *cmask, int64_t Cn, const int lazy, uint8_t *touched) {
    int64_t count = 0;
    for (int64_t g = 0; g < G; g++) {
        const int64_t ref = groups[3 * g + 2];
        int t = 0;
        for (int64_t b = 0; b < B && !t; b++) {
            const double *Rb = bR + 9 * b, *pb = bp + 3 * b, *hb = bh + 3 * b;
            if (!bmask[b * S + ref]) continue;
            if (!box_within(centre_of(cs, ref, lazy), Rb, pb, hb, Rg[g])) continue;
            for (int64_t k = groups[3 * g]; k < groups[3 * g + 1] && !t; k++)
                if (bmask[b * S + k] && box_within(centre_of(cs, k, lazy), Rb, pb, hb, r[k])) t = 1;
        }
        for (int64_t e = 0; e < Cn && !t; e++) {
            if (!cmask[e * S + ref]) continue;
            if (!cylinder_within(centre_of(cs, ref, lazy), cp + 3 * e, crad[e], chalf[e], Rg[g])) continue;
            for (int64_t k = groups[3 * g]; k < groups[3 * g + 1] && !t; k++)
                if (cmask[e * S + k] && cylinder_within(centre_of(cs, k, lazy), cp + 3 * e, crad[e], chalf[e], r[k]))
                    t = 1;
        }
        touched[g] = (uint8_t)t;
        count += t;
    }
    return count;
}

/* Whether, of some pair (P, 2) of groups, two spheres (one of each) are strictly closer than the sum
 * of their radii r (S,) (the groups' bounding spheres, radii Rg, first). */
ALWAYS_INLINE int self_hit(Centres *cs, const double *r, const double *Rg, const int64_t *groups,
                           const int64_t *pairs, int64_t P, const int lazy) {
    for (int64_t p = 0; p < P; p++) {
        const int64_t gi = pairs[2 * p], gj = pairs[2 * p + 1];
        const double *ci = centre_of(cs, groups[3 * gi + 2], lazy), *cj = centre_of(cs, groups[3 * gj + 2], lazy);
        const double ex = ci[0] - cj[0], ey = ci[1] - cj[1], ez = ci[2] - cj[2];
        const double RR = Rg[gi] + Rg[gj];
        if (!(ex * ex + ey * ey + ez * ez < RR * RR)) continue;
        for (int64_t a = groups[3 * gi]; a < groups[3 * gi + 1]; a++) {
            const double *ca = centre_of(cs, a, lazy);
            for (int64_t b = groups[3 * gj]; b < groups[3 * gj + 1]; b++) {
                const double *cb = centre_of(cs, b, lazy);
                const double dx = ca[0] - cb[0], dy = ca[1] - cb[1], dz = ca[2] - cb[2];
                const double rr = r[a] + r[b];
                if (dx * dx + dy * dy + dz * dz < rr * rr) return 1;
            }
        }
    }
    return 0;
}

/* hit (N,): whether some sphere of configuration n (centres C (N, S, 3), radii r: row n at
 * r + n r_stride, r_stride S or 0 for the same radii everywhere) is strictly
 * closer than its radius to some box (bR (B, 3, 3) base_R_box, bp (B, 3), half sizes bh (B, 3),
 * spheres tested bmask (B, S)) or upright cylinder (cp (Cn, 3), radii crad, half heights chalf,
 * cmask (Cn, S)); each configuration stops at its first hit.
 * The spheres come in G groups (groups (G, 3): [start, end, ref), one rigid body each, masks alike
 * within a group); dref (S,) is each sphere's distance from its group's reference sphere's centre.
 * A group is tested first as one sphere about its reference centre of radius max(dref + r) (it holds
 * every member): members are tested only when it may touch. */
/* ers_spheres_hit_primitives of the configurations rows[0 .. N) of C (their centres read in place, not
 * gathered), at the same radii r (S,) for all. */
void ers_spheres_hit_rows(const double *C, const int64_t *rows, const double *r, int64_t N, int64_t S,
                          const int64_t *groups, int64_t G, const double *dref, const double *bR, const double *bp,
                          const double *bh, const uint8_t *bmask, int64_t B, const double *cp, const double *crad,
                          const double *chalf, const uint8_t *cmask, int64_t Cn, uint8_t *hit) {
    double Rg[MAX_GROUPS];
    if (G > MAX_GROUPS) {
        for (int64_t n = 0; n < N; n++) hit[n] = 1;
        return;
    }
    group_radii(r, groups, G, dref, Rg);
    Centres cs = {0};
    for (int64_t n = 0; n < N; n++) {
        cs.C = C + rows[n] * S * 3;
        hit[n] = (uint8_t)env_hit(&cs, r, Rg, S, groups, G, bR, bp, bh, bmask, B, cp, crad, chalf, cmask, Cn, 0);
    }
}

void ers_spheres_hit_primitives(const double *C, const double *r, int64_t r_stride, int64_t N, int64_t S, const int64_t *groups,
                                int64_t G, const double *dref, const double *bR, const double *bp,
                                const double *bh, const uint8_t *bmask, int64_t B, const double *cp,
                                const double *crad, const double *chalf, const uint8_t *cmask, int64_t Cn,
                                uint8_t *hit) {
    double Rg[MAX_GROUPS];
    if (G > MAX_GROUPS) { /* beyond the stack buffer: "may touch" (the caller's exact test decides) */
        for (int64_t n = 0; n < N; n++) hit[n] = 1;
        return;
    }
    Centres cs = {0};
    for (int64_t n = 0; n < N; n++) {
        const double *rn = r + n * r_stride;
        if (n == 0 || r_stride) group_radii(rn, groups, G, dref, Rg);
        cs.C = C + n * S * 3;
        hit[n] = (uint8_t)env_hit(&cs, rn, Rg, S, groups, G, bR, bp, bh, bmask, B, cp, crad, chalf, cmask, Cn, 0);
    }
}

/* hit (N,): whether some registered self-collision pair of geometries may touch in configuration n:
 * pairs (P, 2) are group indices (groups and dref as above; radii r (S,)); a pair may touch when two
 * of its spheres, one of each group, are strictly closer than the sum of their radii (the groups'
 * bounding spheres are tested first). */
void ers_self_spheres_hit(const double *C, const double *r, int64_t N, int64_t S, const int64_t *groups,
                          int64_t G, const double *dref, const int64_t *pairs, int64_t P, uint8_t *hit) {
    double Rg[MAX_GROUPS];
    if (G > MAX_GROUPS) { /* beyond the stack buffer: "may touch" (the caller's exact test decides) */
        for (int64_t n = 0; n < N; n++) hit[n] = 1;
        return;
    }
    group_radii(r, groups, G, dref, Rg);
    Centres cs = {0};
    for (int64_t n = 0; n < N; n++) {
        cs.C = C + n * S * 3;
        hit[n] = (uint8_t)self_hit(&cs, r, Rg, groups, pairs, P, 0);
    }
}

/* hit (N,): ers_spheres_hit_primitives at radii r (row n at r + n r_stride, r_stride S or 0) or
 * ers_self_spheres_hit over pairs (P, 2) (P = 0 for none; with r_stride 0 only), of the sphere
 * centres of configurations q (N, dof) (ers_sphere_centres' arguments): the same tests with the same
 * arithmetic, so the same verdicts, but a sphere's centre is computed only when a test needs it (a
 * group's reference sphere first; its members only when the group's bounding sphere may touch). */
void ers_config_spheres_hit(const double *q, int64_t N, int64_t dof, const double *axes, const double *points,
                            const double *oMi0, const int64_t *sjoint, const double *scentre, int64_t S,
                            const double *r, int64_t r_stride, const int64_t *groups, int64_t G, const double *dref,
                            const double *bR, const double *bp, const double *bh, const uint8_t *bmask, int64_t B,
                            const double *cp, const double *crad, const double *chalf, const uint8_t *cmask,
                            int64_t Cn, const int64_t *pairs, int64_t P, uint8_t *hit) {
    double M[64][12];
    double Rg[MAX_GROUPS];
    double buf[MAX_SPHERES * 3];
    uint8_t have[MAX_SPHERES];
    if (dof + 1 > 64 || G > MAX_GROUPS || S > MAX_SPHERES || (r_stride && P)) {
        for (int64_t n = 0; n < N; n++) hit[n] = 1; /* "may touch": never a silent "free" */
        return;
    }
    Centres cs = {NULL, M, sjoint, scentre, buf, have};
    for (int64_t n = 0; n < N; n++) {
        const double *rn = r + n * r_stride;
        if (n == 0 || r_stride) group_radii(rn, groups, G, dref, Rg);
        joint_placements(q + n * dof, dof, axes, points, oMi0, M);
        for (int64_t k = 0; k < S; k++) have[k] = 0;
        hit[n] = (uint8_t)(env_hit(&cs, rn, Rg, S, groups, G, bR, bp, bh, bmask, B, cp, crad, chalf, cmask, Cn, 1) ||
                           self_hit(&cs, rn, Rg, groups, pairs, P, 1));
    }
}

/* The same test as ers_config_spheres_hit with self-collision pairs (cover radii; no r_stride), but a
 * configuration is not left at its first hit: every "slot" that may touch is found, and each flagged
 * slot's coal pair is listed, so that coal checks those pairs alone (every other pair is proven free
 * by the spheres). Slots: box b and group g at b * G + g, cylinder e and group g at (B + e) * G + g,
 * self pair p at (B + Cn) * G + p; slot_pair (K,) maps each to a coal pair index, or -1 for a pair
 * coal does not check. Out: hit (N,) whether some slot may touch (as ers_config_spheres_hit says),
 * count (N,) the number of pairs listed for configuration n in ids (N, Kmax), or -1 when the inputs
 * exceed the stack buffers or Kmax (then every pair must be checked: never a silent "free"). */
void ers_config_spheres_pairs(const double *q, int64_t N, int64_t dof, const double *axes, const double *points,
                              const double *oMi0, const int64_t *sjoint, const double *scentre, int64_t S,
                              const double *r, const int64_t *groups, int64_t G, const double *dref,
                              const double *bR, const double *bp, const double *bh, const uint8_t *bmask, int64_t B,
                              const double *cp, const double *crad, const double *chalf, const uint8_t *cmask,
                              int64_t Cn, const int64_t *pairs, int64_t P, const int64_t *slot_pair, int64_t Kmax,
                              uint8_t *hit, int64_t *count, int64_t *ids) {
    double M[64][12];
    double Rg[MAX_GROUPS];
    double buf[MAX_SPHERES * 3];
    uint8_t have[MAX_SPHERES];
    const int64_t K = (B + Cn) * G + P;
    if (dof + 1 > 64 || G > MAX_GROUPS || S > MAX_SPHERES || K > Kmax) {
        for (int64_t n = 0; n < N; n++) {
            hit[n] = 1;
            count[n] = -1;
        }
        return;
    }
    group_radii(r, groups, G, dref, Rg);
    Centres cs = {NULL, M, sjoint, scentre, buf, have};
    for (int64_t n = 0; n < N; n++) {
        joint_placements(q + n * dof, dof, axes, points, oMi0, M);
        for (int64_t k = 0; k < S; k++) have[k] = 0;
        int64_t *out = ids + n * Kmax, c = 0;
        uint8_t any = 0;
#define ERS_FLAG(slot)                                  \
    do {                                                \
        any = 1;                                        \
        if (slot_pair[slot] >= 0) out[c++] = slot_pair[slot]; \
    } while (0)
        for (int64_t b = 0; b < B; b++) {
            const double *Rb = bR + 9 * b, *pb = bp + 3 * b, *hb = bh + 3 * b;
            for (int64_t g = 0; g < G; g++) {
                const int64_t ref = groups[3 * g + 2];
                if (!bmask[b * S + ref]) continue;
                if (!(box_distance(centre_of(&cs, ref, 1), Rb, pb, hb) < Rg[g])) continue;
                for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++)
                    if (bmask[b * S + k] && box_distance(centre_of(&cs, k, 1), Rb, pb, hb) < r[k]) {
                        ERS_FLAG(b * G + g);
                        break;
                    }
            }
        }
        for (int64_t e = 0; e < Cn; e++) {
            for (int64_t g = 0; g < G; g++) {
                const int64_t ref = groups[3 * g + 2];
                if (!cmask[e * S + ref]) continue;
                if (!(cylinder_distance(centre_of(&cs, ref, 1), cp + 3 * e, crad[e], chalf[e]) < Rg[g])) continue;
                for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++)
                    if (cmask[e * S + k] && cylinder_distance(centre_of(&cs, k, 1), cp + 3 * e, crad[e], chalf[e]) < r[k]) {
                        ERS_FLAG((B + e) * G + g);
                        break;
                    }
            }
        }
        for (int64_t p = 0; p < P; p++) {
            const int64_t gi = pairs[2 * p], gj = pairs[2 * p + 1];
            const double *ci = centre_of(&cs, groups[3 * gi + 2], 1), *cj = centre_of(&cs, groups[3 * gj + 2], 1);
            const double ex = ci[0] - cj[0], ey = ci[1] - cj[1], ez = ci[2] - cj[2];
            const double RR = Rg[gi] + Rg[gj];
            if (!(ex * ex + ey * ey + ez * ez < RR * RR)) continue;
            int touch = 0;
            for (int64_t a = groups[3 * gi]; a < groups[3 * gi + 1] && !touch; a++) {
                const double *ca = centre_of(&cs, a, 1);
                for (int64_t bb = groups[3 * gj]; bb < groups[3 * gj + 1]; bb++) {
                    const double *cb = centre_of(&cs, bb, 1);
                    const double dx = ca[0] - cb[0], dy = ca[1] - cb[1], dz = ca[2] - cb[2];
                    const double rr = r[a] + r[bb];
                    if (dx * dx + dy * dy + dz * dz < rr * rr) {
                        touch = 1;
                        break;
                    }
                }
            }
            if (touch) ERS_FLAG((B + Cn) * G + p);
        }
#undef ERS_FLAG
        hit[n] = any;
        count[n] = c;
    }
}

static struct PyModuleDef kernels_module = {PyModuleDef_HEAD_INIT, "_kernels", NULL, -1, NULL};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&kernels_module); }

/* The per-direction estimate's count at n bases p (n, 2), world frame (DirectionalModel._survival, the
 * count alone; its NumPy code is the reference, and this follows it operation by operation):
 *   rel = p - cup; w_top = keep_top[bin of the bearing atan2(rel)] (top_bins bins, half to even);
 *   body = prod_k (1 - clip(A_k exp(-|p - pos_k|^2 / (2 sigma_k^2)), 0, 1)) (params (m, 2): A, sigma);
 *   body = 0 where p lies strictly inside one of the R base regions (footprint.blocked: axes rA
 *   (R, M, 2), bounds rlo, rhi (R, M), boxes rbox (R, 2, 2));
 *   out = (side(rel) + top(rel) * w_top) * body, side and top (ny + 2, nx + 2) read bilinearly as
 *   estimator.CupGrid does (first cell centre dx0, dy0, spacing sx, sy).
 * Work whose result is known is skipped, with the same result: body where the count part is 0 (out
 * is 0 x body = 0), the Gaussians of a base in a region (body 0), and a Gaussian whose value is below
 * 2^-55 (A exp(x) < 2^-54, so 1 - g rounds to exactly 1), found by comparing the exponent with
 * log(2^-55 / A) instead of computing exp. At most 16 obstacles' thresholds are kept on the stack;
 * beyond, each is computed as needed. */
static double cupgrid_at(const double *E, int64_t nx, int64_t ny, double fx, double fy) {
    if (fx < 0.0) fx = 0.0;
    if (fx > (double)(nx + 1)) fx = (double)(nx + 1);
    if (fy < 0.0) fy = 0.0;
    if (fy > (double)(ny + 1)) fy = (double)(ny + 1);
    double rx = nearbyint(fx), ry = nearbyint(fy); /* CupGrid.locate's snap to a cell centre (SNAP) */
    if (fabs(fx - rx) < 1e-9) fx = rx;
    if (fabs(fy - ry) < 1e-9) fy = ry;
    int64_t i = (int64_t)floor(fx), j = (int64_t)floor(fy);
    if (i > nx) i = nx;
    if (j > ny) j = ny;
    double t = fx - (double)i, u = fy - (double)j;
    int64_t w = nx + 2;
    return (1 - u) * ((1 - t) * E[j * w + i] + t * E[j * w + i + 1])
           + u * ((1 - t) * E[(j + 1) * w + i] + t * E[(j + 1) * w + i + 1]);
}

void ers_directional_count(const double *p, int64_t n, const double *cup, const double *keep_top, int64_t top_bins,
                           const double *pos, const double *params, int64_t m, const double *rA, const double *rlo,
                           const double *rhi, const double *rbox, int64_t R, int64_t M, const double *side,
                           const double *top, int64_t nx, int64_t ny, double dx0, double dy0, double sx, double sy,
                           double *out) {
    const double two_pi = 2.0 * 3.141592653589793;
    double bx0 = INFINITY, by0 = INFINITY, bx1 = -INFINITY, by1 = -INFINITY;
    for (int64_t r = 0; r < R; ++r) {
        const double *b = rbox + 4 * r;
        if (b[0] < bx0) bx0 = b[0];
        if (b[1] < by0) by0 = b[1];
        if (b[2] > bx1) bx1 = b[2];
        if (b[3] > by1) by1 = b[3];
    }
    double thr_buf[16];
    for (int64_t o = 0; o < m && o < 16; ++o) thr_buf[o] = log(0x1p-55 / params[2 * o]);
    for (int64_t k = 0; k < n; ++k) {
        double px = p[2 * k], py = p[2 * k + 1];
        double rx = px - cup[0], ry = py - cup[1];
        double fx = (rx - dx0) / sx + 1, fy = (ry - dy0) / sy + 1;
        double side_k = cupgrid_at(side, nx, ny, fx, fy), top_k = cupgrid_at(top, nx, ny, fx, fy);
        if (side_k == 0.0 && top_k == 0.0) {
            out[k] = 0.0; /* (0 + 0 w_top) body: body is finite and >= 0 */
            continue;
        }
        /* numpy's mod (the divisor's sign), then round half to even */
        double a = fmod(atan2(ry, rx), two_pi);
        if (a != 0.0) {
            if (a < 0.0) a += two_pi;
        } else {
            a = 0.0;
        }
        int64_t bin = (int64_t)nearbyint(a / (two_pi / (double)top_bins)) % top_bins;
        double w_top = keep_top[bin];
        int in_region = 0;
        if (R > 0 && px > bx0 && px < bx1 && py > by0 && py < by1) {
            for (int64_t r = 0; r < R && !in_region; ++r) {
                const double *b = rbox + 4 * r;
                if (!(px > b[0] && px < b[2] && py > b[1] && py < b[3])) continue;
                int inside = 1;
                for (int64_t j = 0; j < M && inside; ++j) {
                    const double *A = rA + 2 * (r * M + j);
                    double t = px * A[0] + py * A[1];
                    inside = (t > rlo[r * M + j] + 1e-6) && (t < rhi[r * M + j] - 1e-6);
                }
                in_region = inside;
            }
        }
        double body = 1.0;
        if (in_region) {
            body = 0.0;
        } else {
            for (int64_t o = 0; o < m; ++o) {
                double dx = px - pos[2 * o], dy = py - pos[2 * o + 1];
                double r2 = dx * dx + dy * dy, s = params[2 * o + 1];
                double x = -r2 / (2.0 * (s * s));
                double thr = o < 16 ? thr_buf[o] : log(0x1p-55 / params[2 * o]);
                if (x < thr) continue; /* 1 - g is exactly 1 */
                double g = params[2 * o] * exp(x);
                if (g < 0.0) g = 0.0;
                if (g > 1.0) g = 1.0;
                body *= 1.0 - g;
            }
        }
        out[k] = (side_k + top_k * w_top) * body;
    }
}

/* Point p (3,) of a geometry frame placed by T (3 x 4, row-major) into o (3,). */
static inline void place_point(const double *T, const double *p, double *o) {
    for (int a = 0; a < 3; a++) o[a] = T[a * 4] * p[0] + T[a * 4 + 1] * p[1] + T[a * 4 + 2] * p[2] + T[a * 4 + 3];
}

/* The body check's verdicts (blocking/body.py) of configurations q (N, dof) against one padded box or
 * upright cylinder, each configuration's arm base moved by off (N, 3) (arm base frame axes), from
 * bounds of the arm's hulls (arm/spheres.py, HullBounds; every hull in its geometry frame):
 *   L hulls, each on joint ljoint[l] at lplace[l] (3 x 4, joint_T_geom);
 *   an outer polytope per hull, {x : D[k] . x <= hk[l, k]}, hk (L, K) the hull's support along the K
 *   directions D (K, 3), and the polytope's vertices vert[voff[l]:voff[l + 1]] (3 each), its bounding
 *   sphere bsph[l] (centre, radius);
 *   inner spheres inner[ioff[l]:ioff[l + 1]] (centre, radius, 4 each), inside the hull.
 * The obstacle: kind 0 a box (Ro base_R_box, po its centre, half its half sizes), 1 a cylinder about
 * the base's z (po, half = (radius, half height)).
 * out[n]: 2 where some inner sphere is strictly closer than its radius to the obstacle (the hull
 * overlaps it: coal finds the collision), 1 where every hull is proven apart by more than eps (a
 * separating axis: a polytope direction, an obstacle face normal, or for a cylinder the horizontal
 * direction from its axis to the hull; the polytope contains the hull), 0 undecided (coal decides);
 * with group (N,) (or NULL), 3 for a configuration not tested because one before it of the same group
 * (consecutive configurations of one grasp) collides. */
/* One hull against the obstacle, in the hull's geometry frame (hull_code): the obstacle's centre pc and
 * axes A (columns), the hull's supports h (K,) along the polytope directions, its polytope's vertices
 * V (nv, 3) and bounding sphere bs. */
typedef struct {
    double pc[3], A[9];
    const double *h, *V, *bs;
    int64_t nv;
} Apart;

/* Whether separating test t proves the hull apart from the obstacle by more than eps: t < K the
 * polytope's direction D[t] (both supports analytic); K .. K + 2 the obstacle's face normal t - K (a
 * box's three; a cylinder's axis only, K + 2); K + 3 a cylinder's side (the horizontal direction from
 * its axis to the hull). */
static int separates(const Apart *ap, int64_t t, int64_t K, const double *D, int64_t kind, const double *half,
                     double eps) {
    const double *pc = ap->pc, *A = ap->A, *V = ap->V;
    const double rad = half[0], hh = half[1];
    if (t < K) {
        const double *u = D + 3 * t;
        const double uc = u[0] * pc[0] + u[1] * pc[1] + u[2] * pc[2];
        double ho;
        if (kind == 0) {
            ho = 0.0;
            for (int j = 0; j < 3; j++) ho += fabs(u[0] * A[j] + u[1] * A[3 + j] + u[2] * A[6 + j]) * half[j];
        } else if (kind == 2) { /* the sphere that holds the polytope: its lowest point along u is at most
                                 * the polytope's (GJK, with the polytope itself, proves the rest) */
            const double *P = half;
            double w[3];
            for (int k = 0; k < 3; k++) w[k] = u[0] * A[k] + u[1] * A[3 + k] + u[2] * A[6 + k];
            ho = P[5] - (w[0] * P[2] + w[1] * P[3] + w[2] * P[4]);
        } else {
            const double uz = u[0] * A[2] + u[1] * A[5] + u[2] * A[8];
            const double s2 = 1.0 - uz * uz;
            ho = hh * fabs(uz) + rad * (s2 > 0.0 ? sqrt(s2) : 0.0);
        }
        return uc - ho > ap->h[t] + eps;
    }
    if (t < K + 3) {
        const int64_t j = t - K;
        if (kind == 2 || (kind != 0 && j != 2)) return 0;
        const double ax = A[j], ay = A[3 + j], az = A[6 + j];
        const double c0 = ax * pc[0] + ay * pc[1] + az * pc[2], hj = kind == 0 ? half[j] : hh;
        double lo = INFINITY, hi = -INFINITY;
        for (int64_t v = 0; v < ap->nv; v++) {
            const double d = ax * V[3 * v] + ay * V[3 * v + 1] + az * V[3 * v + 2];
            if (d < lo) lo = d;
            if (d > hi) hi = d;
        }
        return lo > c0 + hj + eps || hi < c0 - hj - eps;
    }
    if (kind != 1) return 0;
    const double *bs = ap->bs;
    const double ax = A[2], ay = A[5], az = A[8];
    double w[3] = {bs[0] - pc[0], bs[1] - pc[1], bs[2] - pc[2]};
    const double wa = w[0] * ax + w[1] * ay + w[2] * az;
    w[0] -= wa * ax;
    w[1] -= wa * ay;
    w[2] -= wa * az;
    const double wn = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    if (!(wn > 1e-12)) return 0;
    double lo = INFINITY;
    for (int64_t v = 0; v < ap->nv; v++) {
        const double d = ((V[3 * v] - pc[0]) * w[0] + (V[3 * v + 1] - pc[1]) * w[1] + (V[3 * v + 2] - pc[2]) * w[2]) / wn;
        if (d < lo) lo = d;
    }
    return lo > rad + eps;
}

/* GJK between one solid hull and the obstacle, in the hull's geometry frame (hull_code's last test):
 * the hull's points V (nv, 3), their vertex graph (noff (nv + 1,) into nbr, local indices) for a hill
 * climbing support from *start (updated: consecutive configurations are close), the obstacle as in
 * Apart (pc, A, half; kind 0 a box, 1 a cylinder about A's third column). Returns 2 where a ball of
 * radius hit_margin about the origin lies inside a tetrahedron of the Minkowski difference's support
 * points (the hull overlaps the obstacle by more than that: coal finds the collision), 1 where a support
 * plane separates them by more than eps, 0 where neither is proven (coal decides). */
typedef struct {
    const double *V, *pc, *A, *half;
    const int64_t *noff, *nbr;
    int64_t start, kind;
    int64_t ostart; /* a polytope obstacle's (kind 2) hill climbing start (updated) */
} GjkPair;

static inline double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static inline void sub3(const double *a, const double *b, double *o) {
    o[0] = a[0] - b[0];
    o[1] = a[1] - b[1];
    o[2] = a[2] - b[2];
}
static inline void cross3(const double *a, const double *b, double *o) {
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}
static inline void copy3(const double *a, double *o) {
    o[0] = a[0];
    o[1] = a[1];
    o[2] = a[2];
}
/* (a x b) x a: the direction perpendicular to a, towards b's side */
static inline void triple3(const double *a, const double *b, double *o) {
    double t[3];
    cross3(a, b, t);
    cross3(t, a, o);
}

/* The Minkowski difference's support point along d: the hull's (hill climbing on a convex polytope's
 * vertex graph: a local maximum is the maximum) less the obstacle's along -d. */
/* The vertex of points V with the largest d . v, climbing their vertex graph (noff, nbr) from *start
 * (updated): a local maximum of a linear function on a convex polytope's vertices is its maximum. */
ALWAYS_INLINE int64_t hull_vertex_climb(const double *V, const int64_t *noff, const int64_t *nbr, int64_t *start,
                                        const double *d) {
    int64_t bi = *start;
    double best = dot3(V + 3 * bi, d);
    for (;;) {
        int64_t next = -1;
        for (int64_t k = noff[bi]; k < noff[bi + 1]; k++) {
            const int64_t v = nbr[k];
            const double s = dot3(V + 3 * v, d);
            if (s > best) {
                best = s;
                next = v;
            }
        }
        if (next < 0) break;
        bi = next;
    }
    *start = bi;
    return bi;
}

static void gjk_support(GjkPair *p, const double *d, double *out) {
    const double *V = p->V;
    const int64_t bi = hull_vertex_climb(V, p->noff, p->nbr, &p->start, d);
    double o[3];
    copy3(p->pc, o);
    const double *A = p->A;
    if (p->kind == 2) { /* the polytope's vertex farthest along -d: its frame's direction A^T (-d) */
        double w[3];
        for (int k = 0; k < 3; k++) w[k] = -(d[0] * A[k] + d[1] * A[3 + k] + d[2] * A[6 + k]);
        const double *v = POLY_V(p->half) + 3 * poly_climb(p->half, w, &p->ostart);
        for (int a = 0; a < 3; a++) o[a] += A[3 * a] * v[0] + A[3 * a + 1] * v[1] + A[3 * a + 2] * v[2];
    } else if (p->kind == 0) {
        for (int j = 0; j < 3; j++) {
            const double aj[3] = {A[j], A[3 + j], A[6 + j]};
            const double s = dot3(d, aj) <= 0.0 ? p->half[j] : -p->half[j]; /* along -d */
            o[0] += s * aj[0];
            o[1] += s * aj[1];
            o[2] += s * aj[2];
        }
    } else {
        const double a[3] = {A[2], A[5], A[8]};
        const double ua = -dot3(d, a);
        const double s = ua >= 0.0 ? p->half[1] : -p->half[1];
        const double w[3] = {-d[0] - ua * a[0], -d[1] - ua * a[1], -d[2] - ua * a[2]};
        const double wn = sqrt(dot3(w, w));
        o[0] += s * a[0];
        o[1] += s * a[1];
        o[2] += s * a[2];
        if (wn > 0.0) {
            const double k = p->half[0] / wn;
            o[0] += k * w[0];
            o[1] += k * w[1];
            o[2] += k * w[2];
        }
    }
    sub3(V + 3 * bi, o, out);
}

/* Whether a ball of radius margin about the origin lies inside tetrahedron S (4 points). */
static int gjk_encloses(double S[4][3], double margin) {
    static const int F[4][4] = {{0, 1, 2, 3}, {0, 1, 3, 2}, {0, 2, 3, 1}, {1, 2, 3, 0}};
    for (int f = 0; f < 4; f++) {
        const double *p0 = S[F[f][0]], *p1 = S[F[f][1]], *p2 = S[F[f][2]], *p3 = S[F[f][3]];
        double e1[3], e2[3], nrm[3], w[3];
        sub3(p1, p0, e1);
        sub3(p2, p0, e2);
        cross3(e1, e2, nrm);
        const double nn = sqrt(dot3(nrm, nrm));
        if (!(nn > 1e-15)) return 0;
        sub3(p3, p0, w);
        const double side = dot3(nrm, w) > 0.0 ? 1.0 : -1.0;
        if (!(side * -dot3(nrm, p0) / nn > margin)) return 0; /* the origin's distance inside this face */
    }
    return 1;
}

/* The triangle S[0] (newest), S[1], S[2]: keep the feature nearest the origin, d towards it. */
static void gjk_triangle(double S[4][3], int *n, double *d) {
    const double ao[3] = {-S[0][0], -S[0][1], -S[0][2]};
    double ab[3], ac[3], abc[3], out_ac[3], out_ab[3];
    sub3(S[1], S[0], ab);
    sub3(S[2], S[0], ac);
    cross3(ab, ac, abc);
    cross3(abc, ac, out_ac);
    cross3(ab, abc, out_ab);
    if (dot3(out_ac, ao) > 0.0 && dot3(ac, ao) > 0.0) { /* the edge AC */
        copy3(S[2], S[1]);
        *n = 2;
        triple3(ac, ao, d);
        return;
    }
    if (dot3(out_ac, ao) > 0.0 || dot3(out_ab, ao) > 0.0) {
        if (dot3(ab, ao) > 0.0) { /* the edge AB */
            *n = 2;
            triple3(ab, ao, d);
        } else { /* the point A */
            *n = 1;
            copy3(ao, d);
        }
        return;
    }
    if (dot3(abc, ao) > 0.0) { /* above the triangle */
        copy3(abc, d);
    } else { /* below: the winding flipped, so that the origin is above */
        double t[3];
        copy3(S[1], t);
        copy3(S[2], S[1]);
        copy3(t, S[2]);
        d[0] = -abc[0], d[1] = -abc[1], d[2] = -abc[2];
    }
}

/* GJK's test of the support point a along d (|d| = dn): 1 where its plane separates the two by more than
 * eps (d into sep, unless NULL), 0 where it makes no progress (the origin near the boundary), else -1 and
 * a pushed onto the simplex S (n points, n + 1 after). The one test of gjk() and gjk_hullpair(). */
ALWAYS_INLINE int gjk_push(double S[4][3], int *n, const double *a, const double *d, double dn, double eps,
                           double *sep) {
    const double ad = dot3(a, d);
    if (ad < -eps * dn) { /* every point x of the difference: x . d / |d| < -eps */
        if (sep != NULL) copy3(d, sep);
        return 1;
    }
    double best = -INFINITY;
    for (int k = 0; k < *n; k++) {
        const double s = dot3(S[k], d);
        if (s > best) best = s;
    }
    if (ad - best <= 1e-12 * dn) return 0;
    for (int k = *n; k > 0; k--) copy3(S[k - 1], S[k]);
    copy3(a, S[0]);
    (*n)++;
    return -1;
}

/* GJK's simplex after the support point S[0] joined it (n points, n >= 2): reduced to the part nearest the
 * origin and the next direction d; 2 where a tetrahedron holds the origin (gjk_encloses, hit_margin), 0
 * where the origin is too near a face to go on, -1 to go on. The one update of gjk() and gjk_hullpair(). */
ALWAYS_INLINE int gjk_simplex(double S[4][3], int *n, double *d, double hit_margin) {
    if (*n == 2) {
        const double ao[3] = {-S[0][0], -S[0][1], -S[0][2]};
        double ab[3];
        sub3(S[1], S[0], ab);
        if (dot3(ab, ao) > 0.0) {
            triple3(ab, ao, d);
        } else {
            *n = 1;
            copy3(ao, d);
        }
    } else if (*n == 3) {
        gjk_triangle(S, n, d);
    } else {
        if (gjk_encloses(S, hit_margin)) return 2;
        /* the face of A (ABC, ACD, ADB) the origin is farthest outside of; none: inside, too near a face */
        const double ao[3] = {-S[0][0], -S[0][1], -S[0][2]};
        double ab[3], ac[3], ad3[3], n1[3], n2[3], n3[3];
        sub3(S[1], S[0], ab);
        sub3(S[2], S[0], ac);
        sub3(S[3], S[0], ad3);
        cross3(ab, ac, n1);
        cross3(ac, ad3, n2);
        cross3(ad3, ab, n3);
        if (dot3(n1, ad3) > 0.0) n1[0] = -n1[0], n1[1] = -n1[1], n1[2] = -n1[2];
        if (dot3(n2, ab) > 0.0) n2[0] = -n2[0], n2[1] = -n2[1], n2[2] = -n2[2];
        if (dot3(n3, ac) > 0.0) n3[0] = -n3[0], n3[1] = -n3[1], n3[2] = -n3[2];
        const double s1 = dot3(n1, ao), s2 = dot3(n2, ao), s3 = dot3(n3, ao);
        if (s1 > 0.0 && s1 >= s2 && s1 >= s3) {
            /* ABC: S[0..2] already */
        } else if (s2 > 0.0 && s2 >= s3) { /* ACD */
            copy3(S[2], S[1]);
            copy3(S[3], S[2]);
        } else if (s3 > 0.0) { /* ADB */
            double b[3];
            copy3(S[1], b);
            copy3(S[3], S[1]);
            copy3(b, S[2]);
        } else {
            return 0;
        }
        *n = 3;
        gjk_triangle(S, n, d);
    }
    return -1;
}

static int gjk(GjkPair *p, double eps, double hit_margin, double *sep) {
    double S[4][3], d[3];
    sub3(p->V + 3 * p->start, p->pc, d);
    if (!(dot3(d, d) > 1e-24)) d[0] = 1.0, d[1] = 0.0, d[2] = 0.0;
    gjk_support(p, d, S[0]);
    int n = 1;
    d[0] = -S[0][0], d[1] = -S[0][1], d[2] = -S[0][2];
    for (int it = 0; it < 64; it++) {
        const double dn = sqrt(dot3(d, d));
        if (!(dn > 1e-14)) return 0;
        double a[3];
        gjk_support(p, d, a);
        const int k = gjk_push(S, &n, a, d, dn, eps, sep);
        if (k >= 0) return k;
        const int r = gjk_simplex(S, &n, d, hit_margin);
        if (r >= 0) return r;
    }
    return 0;
}

/* gjk() of one solid hull (points V (nv, 3) and its vertex graph noff, nbr, local indices; geometry
 * frame) against a box or cylinder (pc, A, half, kind: as Apart's), for tests: 2 overlap, 1 apart, 0. */
int64_t ers_gjk_code(const double *V, const int64_t *noff, const int64_t *nbr, const double *pc, const double *A,
                     const double *half, int64_t kind, double eps, double hit_margin) {
    GjkPair p = {V, pc, A, half, noff, nbr, 0, kind};
    return gjk(&p, eps, hit_margin, NULL);
}

/* The solid hulls' points for GJK (hull_code's last test), or NULL: points[off[l] .. off[l + 1]) (3 each)
 * of hull l (none: not a solid, coal decides), their vertex graph noff (per point, into nbr; local
 * indices), each hull's hill climbing start (updated), the overlap GJK must prove (m). */
typedef struct {
    const double *points;
    const int64_t *off, *noff, *nbr;
    int64_t *start;
    double hit_margin;
    double (*dir)[3]; /* each hull's direction that proved it apart last by GJK (hint K + 4), or NULL */
} Solid;

/* Whether direction d (3,), in the hull's geometry frame, separates the solid hull gp from the obstacle
 * by more than eps: GJK's own test (the Minkowski difference's support along d, the hull's found by
 * hill climbing from gp->start, updated), for the direction that proved the hull apart at the last
 * configuration (hull_code's hint K + 4). */
static int gjk_direction_separates(GjkPair *gp, const double *d, double eps) {
    const double dn = sqrt(dot3(d, d));
    if (!(dn > 1e-14)) return 0;
    double a[3];
    gjk_support(gp, d, a);
    return dot3(a, d) < -eps * dn;
}

/* The verdict (2, 1 or 0, as ers_hull_verdicts') of one configuration whose joint placements are M,
 * its arm base moved by o (3,), the hulls tried from the last (the hand's) to the first; with a sure
 * collision, *which (or NULL) is the hull that showed it. hint (L,) or NULL: each hull's last separating test (separates; K + 4:
 * the direction with which GJK proved it apart, kept in solid->dir), tried first and updated (the verdict
 * is the same whatever it holds: each is a proof of "apart" by more than eps). lnear (L,) or NULL: the hulls that may
 * touch (the others are known apart: their sphere cover is). */
static uint8_t hull_code(double M[][12], const double *o, int64_t L, const int64_t *ljoint, const double *lplace,
                         int64_t K, const double *D, const double *hk, const double *vert, const int64_t *voff,
                         const double *bsph, const double *inner, const int64_t *ioff, int64_t kind,
                         const double *Ro, const double *po, const double *half, double eps, int64_t *hint,
                         const uint8_t *lnear, Solid *solid, int64_t *which) {
    double T[64][12];
    const double rad = half[0], hh = half[1];
    for (int64_t l = 0; l < L; l++) { /* T[l] = M[joint] lplace[l], then moved by off (the hulls that may touch) */
        if (lnear != NULL && !lnear[l]) continue;
        const double *J = M[ljoint[l]], *P = lplace + 12 * l;
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 4; b++) {
                double acc = J[a * 4] * P[b] + J[a * 4 + 1] * P[4 + b] + J[a * 4 + 2] * P[8 + b];
                if (b == 3) acc += J[a * 4 + 3] + o[a];
                T[l][a * 4 + b] = acc;
            }
    }
    /* a hull whose polytope's bounding sphere is apart is apart (and so are its inner spheres) */
    int64_t nearl[64], nn = 0;
    for (int64_t l = 0; l < L; l++) {
        if (lnear != NULL && !lnear[l]) continue; /* its spheres, which hold it, are apart */
        const double *R = T[l], *bs = bsph + 4 * l;
        double c[3];
        place_point(R, bs, c);
        const double d = kind == 0   ? box_distance(c, Ro, po, half)
                         : kind == 1 ? cylinder_distance(c, po, rad, hh)
                                     : poly_distance_lb(c, Ro, po, half);
        if (!(d > bs[3] + eps)) nearl[nn++] = l;
    }
    /* each near hull in its geometry frame, and the separating test that proved it apart last (hint:
     * consecutive configurations of a grasp are close) tried first: a hull it proves apart has no inner
     * sphere meeting the obstacle either, so only the others' inner spheres are tested (the same
     * verdict, about a quarter of the inner spheres' tests) */
    Apart aps[64];
    int64_t left[64], nl = 0;
    const int64_t n_tests = K + 4;
    for (int64_t m = nn - 1; m >= 0; m--) {
        const int64_t l = nearl[m];
        const double *R = T[l];
        Apart *ap = aps + l;
        ap->bs = bsph + 4 * l;
        /* the obstacle in the geometry frame: centre pc = R^T (po - t), axes A[:, k] = R^T Ro[:, k] */
        const double e0 = po[0] - R[3], e1 = po[1] - R[7], e2 = po[2] - R[11];
        for (int a = 0; a < 3; a++) {
            ap->pc[a] = R[a] * e0 + R[4 + a] * e1 + R[8 + a] * e2;
            for (int k = 0; k < 3; k++) ap->A[a * 3 + k] = R[a] * Ro[k] + R[4 + a] * Ro[3 + k] + R[8 + a] * Ro[6 + k];
        }
        ap->h = hk + K * l;
        ap->V = vert + 3 * voff[l];
        ap->nv = voff[l + 1] - voff[l];
        const int64_t first = hint != NULL ? hint[l] : -1;
        if (first >= 0 && first < n_tests && separates(ap, first, K, D, kind, half, eps)) continue;
        if (first == n_tests && solid != NULL && solid->dir != NULL && solid->off[l + 1] > solid->off[l]) {
            /* GJK proved it apart last: its direction first (a support plane, GJK's own test) */
            GjkPair gp = {solid->points + 3 * solid->off[l], ap->pc, ap->A, half, solid->noff + solid->off[l],
                          solid->nbr, solid->start[l], kind};
            const int apart = gjk_direction_separates(&gp, solid->dir[l], eps);
            solid->start[l] = gp.start;
            if (apart) continue;
        }
        left[nl++] = l; /* the hand's first, as in nearl from the last */
    }
    for (int64_t m = 0; m < nl && kind != 2; m++) { /* inner spheres: a sure collision (the hand first: see
                                                          * which); a polytope's overlap is GJK's to prove */
        const int64_t l = left[m];
        const double *R = T[l];
        for (int64_t i = ioff[l]; i < ioff[l + 1]; i++) {
            const double *s = inner + 4 * i;
            double c[3];
            place_point(R, s, c);
            const double d = kind == 0 ? box_distance(c, Ro, po, half) : cylinder_distance(c, po, rad, hh);
            if (d < s[3]) {
                if (which != NULL) *which = l;
                return 2;
            }
        }
    }
    for (int64_t m = 0; m < nl; m++) { /* outer polytopes: proven apart, hull by hull */
        const int64_t l = left[m];
        Apart *ap = aps + l;
        /* any separating test proves the hull apart, whichever is tried first: the hint failed, so all the
         * others in order */
        const int64_t first = hint != NULL ? hint[l] : -1;
        int64_t found = -1;
        for (int64_t t = 0; t < n_tests && found < 0; t++)
            if (t != first && separates(ap, t, K, D, kind, half, eps)) found = t;
        if (found < 0) {
            /* no separating axis of the polytope: GJK on the hull itself, where it is a solid */
            if (solid == NULL || solid->off[l + 1] == solid->off[l]) return 0;
            GjkPair gp = {solid->points + 3 * solid->off[l], ap->pc, ap->A, half, solid->noff + solid->off[l],
                          solid->nbr, solid->start[l], kind};
            const int g = gjk(&gp, eps, solid->hit_margin, solid->dir != NULL ? solid->dir[l] : NULL);
            solid->start[l] = gp.start;
            if (g == 2) {
                if (which != NULL) *which = l;
                return 2;
            }
            if (g == 0) return 0;
            if (hint != NULL && solid->dir != NULL) hint[l] = n_tests; /* its direction first next time */
            continue;
        }
        if (hint != NULL) hint[l] = found;
    }
    return 1;
}

void ers_hull_verdicts(const double *q, int64_t N, int64_t dof, const double *axes, const double *points,
                       const double *oMi0, const double *off, const int64_t *group, int64_t L,
                       const int64_t *ljoint, const double *lplace,
                       int64_t K, const double *D, const double *hk, const double *vert, const int64_t *voff,
                       const double *bsph, const double *inner, const int64_t *ioff, int64_t kind,
                       const double *Ro, const double *po, const double *half, double eps, uint8_t *out) {
    double M[64][12];
    if (dof + 1 > 64 || L > 64) return;
    int64_t hint[64];
    for (int64_t l = 0; l < L; l++) hint[l] = -1;
    int run_hit = 0; /* a sure collision in the current run of one group */
    for (int64_t n = 0; n < N; n++) {
        if (group != NULL && n > 0 && group[n] != group[n - 1]) run_hit = 0;
        if (run_hit) {
            out[n] = 3;
            continue;
        }
        joint_placements(q + n * dof, dof, axes, points, oMi0, M);
        out[n] = hull_code(M, off + 3 * n, L, ljoint, lplace, K, D, hk, vert, voff, bsph, inner, ioff, kind, Ro, po,
                           half, eps, hint, NULL, NULL, NULL);
        if (out[n] == 2 && group != NULL) run_hit = 1;
    }
}

/* The body check of one obstacle (arm/recheck.py, Recheck.configurations_hit) in one pass: configurations rows[0 .. N) of q
 * (.., dof), in runs of one grasp each (owner[rows[n]], consecutive), each with its arm base at
 * (base[owner] (E, 2), z) in the frame of the cup (x, y) and the table top (z), m. A configuration is
 *   apart where its box (lo, hi (.., 3) per configuration, or NULL) misses the obstacle's bound (blo,
 *     bhi) or none of its spheres (centres C (.., S, 3) in that frame, or NULL: computed) touches the
 *     padded obstacle (bR .. cmask: a one-obstacle sphere scene, as ers_spheres_hit_rows');
 *   else as its hulls' verdict says (hull_code): a sure collision, apart, or undecided; a hull whose
 *     spheres (group lgroup[l] (L,), -1 for none; or NULL) all miss the obstacle is apart.
 * Out: blocked[e] = 1 for every grasp with a sure collision (the rest of its run is not tested);
 * undecided[0 .. *n_undecided) the undecided rows (indices into q) of the other grasps, in order: coal
 * decides them; hit_hull[e] (or NULL) the hull that showed grasp e's sure collision (the hulls
 * are tried from the hand back: a hand hull is named where its inner spheres meet the obstacle). With spoints (or NULL: none), the solid hulls' points and vertex graph (Solid), a hull
 * that no separating axis of its polytope proves apart goes to GJK on the hull itself (gjk), which
 * decides most of what coal would. placements (.., dof + 1, 12), or NULL: each configuration's joint
 * placements (ers_joint_placements: the same numbers), read instead of computed. Every row must be
 * below n_configs (the rows of owner, q, C, lo, hi and placements) and its grasp below n_grasps (of
 * blocked, base and hit_hull), else *fault is set (1: a row, 2: a grasp) and the pass stops there, its
 * outputs unread (hit_hull may hold the grasps blocked before the fault). The verdicts are those of
 * the box test, ers_spheres_hit_rows and ers_hull_verdicts one after the other (the same arithmetic); work
 * whose result is known is skipped. */
/* The version of this file's functions and their arguments (kernels.KERNELS_VERSION must match). */
int64_t ers_kernels_version(void) { return 6; }

void ers_body_codes(const int64_t *rows, int64_t N, const int64_t *owner, const double *q, int64_t dof,
                    const double *base, double z, const double *lo, const double *hi, const double *blo,
                    const double *bhi, const double *C, const double *axes, const double *points,
                    const double *oMi0, const int64_t *sjoint, const double *scentre, int64_t S, const double *r,
                    const int64_t *groups, int64_t G, const double *dref, const double *bR, const double *bp,
                    const double *bh, const uint8_t *bmask, int64_t B, const double *cp, const double *crad,
                    const double *chalf, const uint8_t *cmask, int64_t Cn, int64_t L, const int64_t *ljoint,
                    const double *lplace, int64_t K, const double *D, const double *hk, const double *vert,
                    const int64_t *voff, const double *bsph, const double *inner, const int64_t *ioff, int64_t kind,
                    const double *Ro, const double *po, const double *half, double eps, const int64_t *lgroup,
                    uint8_t *blocked, int64_t *undecided, int64_t *n_undecided, const double *spoints,
                    const int64_t *soff, const int64_t *snoff, const int64_t *snbr, double hit_margin,
                    int64_t *hit_hull, const double *placements, int64_t n_configs, int64_t n_grasps,
                    int64_t *fault) {
    int64_t which = -1;
    double M[64][12];
    double Rg[MAX_GROUPS];
    int64_t sstart[64] = {0};
    double sdir[64][3];
    Solid solid = {spoints, soff, snoff, snbr, sstart, hit_margin, sdir};
    double buf[MAX_SPHERES * 3];
    uint8_t have[MAX_SPHERES];
    uint8_t touched[MAX_GROUPS], lnear[64];
    int64_t c = 0;
    if (dof + 1 > 64 || L > 64 || G > MAX_GROUPS || S > MAX_SPHERES) { /* coal decides all: never a silent "free" */
        for (int64_t n = 0; n < N; n++) undecided[c++] = rows[n];
        *n_undecided = c;
        return;
    }
    group_radii(r, groups, G, dref, Rg);
    int64_t hint[64];
    for (int64_t l = 0; l < L; l++) hint[l] = -1;
    int64_t current = -1, run_start = 0; /* the grasp of the run, its first undecided row's slot */
    for (int64_t n = 0; n < N; n++) {
        const int64_t i = rows[n];
        if (i < 0 || i >= n_configs) { /* never a read beyond the arrays: the caller raises */
            *fault = 1;
            return;
        }
        const int64_t e = owner[i];
        if (e < 0 || e >= n_grasps) {
            *fault = 2;
            return;
        }
        if (e != current) {
            current = e;
            run_start = c;
        }
        if (blocked[e]) continue;
        if (lo != NULL) {
            const double *l = lo + 3 * i, *h = hi + 3 * i;
            if (!(l[0] <= bhi[0] && l[1] <= bhi[1] && l[2] <= bhi[2] && h[0] >= blo[0] && h[1] >= blo[1] &&
                  h[2] >= blo[2]))
                continue;
        }
        const double o[3] = {base[2 * e], base[2 * e + 1], z};
        int computed = 0, hit;
        if (C != NULL) {
            Centres cs = {C + i * S * 3, NULL, NULL, NULL, NULL, NULL, NULL};
            hit = env_groups(&cs, r, Rg, S, groups, G, bR, bp, bh, bmask, B, cp, crad, chalf, cmask, Cn, 0, touched) > 0;
        } else {
            joint_placements(q + i * dof, dof, axes, points, oMi0, M);
            computed = 1;
            for (int64_t k = 0; k < S; k++) have[k] = 0;
            Centres cs = {NULL, M, sjoint, scentre, buf, have, o};
            hit = env_groups(&cs, r, Rg, S, groups, G, bR, bp, bh, bmask, B, cp, crad, chalf, cmask, Cn, 1, touched) > 0;
        }
        if (!hit) continue;
        double (*Mi)[12] = M;
        if (placements != NULL) /* the configuration's joint placements, computed once (ers_joint_placements) */
            Mi = (double (*)[12])(placements + i * (dof + 1) * 12);
        else if (!computed)
            joint_placements(q + i * dof, dof, axes, points, oMi0, M);
        for (int64_t l = 0; l < L; l++) lnear[l] = lgroup == NULL || lgroup[l] < 0 || touched[lgroup[l]];
        const uint8_t v = hull_code(Mi, o, L, ljoint, lplace, K, D, hk, vert, voff, bsph, inner, ioff, kind, Ro, po,
                                    half, eps, hint, lnear, spoints != NULL ? &solid : NULL, &which);
        if (v == 2) {
            blocked[e] = 1;
            if (hit_hull != NULL) hit_hull[e] = which;
            c = run_start; /* its undecided rows need no coal call */
        } else if (v == 0) {
            undecided[c++] = i;
        }
    }
    *n_undecided = c;
}

/* The boxes lo, hi (N, 3) of configurations' spheres: centres C (N, S, 3), radii r (S,) (the body
 * check's per-configuration boxes, blocking/body.py; its NumPy twin is body._boxes). */
void ers_sphere_boxes(const double *C, int64_t N, int64_t S, const double *r, double *lo, double *hi) {
    for (int64_t n = 0; n < N; n++) {
        double l0 = INFINITY, l1 = INFINITY, l2 = INFINITY, h0 = -INFINITY, h1 = -INFINITY, h2 = -INFINITY;
        const double *c = C + n * S * 3;
        for (int64_t s = 0; s < S; s++) {
            const double rs = r[s], x = c[3 * s], y = c[3 * s + 1], z = c[3 * s + 2];
            if (x - rs < l0) l0 = x - rs;
            if (y - rs < l1) l1 = y - rs;
            if (z - rs < l2) l2 = z - rs;
            if (x + rs > h0) h0 = x + rs;
            if (y + rs > h1) h1 = y + rs;
            if (z + rs > h2) h2 = z + rs;
        }
        lo[3 * n] = l0, lo[3 * n + 1] = l1, lo[3 * n + 2] = l2;
        hi[3 * n] = h0, hi[3 * n + 1] = h1, hi[3 * n + 2] = h2;
    }
}

/* The joint placements out (N, dof + 1, 12: 3 x 4 each, row-major) of configurations q (N, dof), as the
 * body pass computes them (joint_placements; the same numbers), for its placements argument: the
 * cached grasps' configurations do not change, so their placements are computed once. */
void ers_joint_placements(const double *q, int64_t N, int64_t dof, const double *axes, const double *points,
                          const double *oMi0, double *out) {
    if (dof + 1 > 64) return;
    for (int64_t n = 0; n < N; n++)
        joint_placements(q + n * dof, dof, axes, points, oMi0, (double (*)[12])(out + n * (dof + 1) * 12));
}

/* The swept test of a chain of configurations (ers_swept_unresolved): one run's state. Its centre
 * configuration's joint placements M, each sphere's centre there (computed once: have) and its growth
 * over the run (grow, once: hg), the run's half-extents h (dof,). */
typedef struct {
    double (*M)[12];
    const int64_t *sjoint;
    const double *scentre;
    const double *aloc; /* (dof, 3) each joint's axis in its own frame */
    const double *h;
    int64_t dof;
    double *buf;
    uint8_t *have;
    double *grow;
    uint8_t *hg;
} Swept;

static inline const double *swept_centre(Swept *sw, int64_t k) {
    if (!sw->have[k]) {
        sphere_centre(sw->M, sw->sjoint, sw->scentre, k, sw->buf + 3 * k);
        sw->have[k] = 1;
    }
    return sw->buf + 3 * k;
}

/* How far sphere k's centre moves at most over the run's box, turning the joints of rows from .. its
 * joint: sum_j h[j] l_j, l_j the distance from joint j's axis to the centre at the run's centre
 * configuration. (Move the joints one after the other, in order, from the centre configuration to any
 * configuration of the box: while joint j turns, the joints after it are at their centre values, so
 * the centre's distance from its axis is l_j (the joints before it move both rigidly), and a turn by
 * at most h[j] moves the centre by at most h[j] l_j.) */
static double swept_grow(Swept *sw, int64_t k, int64_t from) {
    const double *c = swept_centre(sw, k);
    double g = 0.0;
    const int64_t sj = sw->sjoint[k] < sw->dof ? sw->sjoint[k] : sw->dof;
    for (int64_t j = from; j < sj; j++) {
        const double hj = sw->h[j];
        if (hj == 0.0) continue;
        const double *J = sw->M[j + 1], *a = sw->aloc + 3 * j;
        const double w0 = J[0] * a[0] + J[1] * a[1] + J[2] * a[2];
        const double w1 = J[4] * a[0] + J[5] * a[1] + J[6] * a[2];
        const double w2 = J[8] * a[0] + J[9] * a[1] + J[10] * a[2];
        const double d0 = c[0] - J[3], d1 = c[1] - J[7], d2 = c[2] - J[11];
        const double t = d0 * w0 + d1 * w1 + d2 * w2;
        double l2 = d0 * d0 + d1 * d1 + d2 * d2 - t * t;
        g += hj * sqrt(l2 > 0.0 ? l2 : 0.0);
    }
    return g;
}

static inline double swept_grow_full(Swept *sw, int64_t k) {
    if (!sw->hg[k]) {
        sw->grow[k] = swept_grow(sw, k, 0);
        sw->hg[k] = 1;
    }
    return sw->grow[k];
}

/* The swept test of a chain of configurations Q (n, dof), in motion order (a straight segment's check
 * points, an approach's steps and the points between them): which of them the spheres cannot prove
 * collision-free, testing whole runs of them at once. A run Q[lo .. hi] lies in the joint-space box
 * of its per-joint minima and maxima (centre m, half-extents h); sphere k at every configuration of
 * the box lies inside the sphere about its centre at m grown by swept_grow (+ margin, m, for the
 * rounding). Where those grown spheres are apart from every box and cylinder (the tests and masks of
 * ers_config_spheres_hit; a group's bound: its reference sphere's growth plus, per member, the sum of
 * h times the member's distance from the reference) and every self pair (pairs (P, 2) of groups; of a
 * pair, only the group on the later joint grows, by the joints after the other group's: the distance
 * between two bodies does not change with the joints before both), every configuration of the run is
 * proven free by its own spheres, as ers_config_spheres_hit would prove it. Else the run is halved,
 * down to runs of at most leaf configurations, or of at most hit_leaf where a sphere at m itself (not
 * grown) may touch, whose configurations are marked unresolved[i] = 1 (the caller tests them one by
 * one). aloc (dof, 3): each joint's axis in its own frame (oMi0's rotation transposed times axes).
 * stats[0] += the runs tested, stats[1] += the configurations marked. Beyond the stack buffers every
 * configuration is marked (never a silent "free"). */
void ers_swept_unresolved(const double *Q, int64_t n, int64_t dof, const double *axes, const double *points,
                          const double *oMi0, const int64_t *sjoint, const double *scentre, int64_t S,
                          const double *r, const int64_t *groups, int64_t G, const double *dref, const double *aloc,
                          const double *bR, const double *bp, const double *bh, const uint8_t *bmask, int64_t B,
                          const double *cp, const double *crad, const double *chalf, const uint8_t *cmask,
                          int64_t Cn, const int64_t *pairs, int64_t P, int64_t leaf, int64_t hit_leaf, double margin,
                          uint8_t *unresolved, int64_t *stats) {
    double M[64][12];
    double Rg0[MAX_GROUPS], Rg[MAX_GROUPS];
    double buf[MAX_SPHERES * 3], grow[MAX_SPHERES], rel[MAX_SPHERES];
    uint8_t have[MAX_SPHERES], hg[MAX_SPHERES];
    double mid[64], h[64], Hc[65];
    int64_t stack[2 * 128];
    if (dof + 1 > 64 || G > MAX_GROUPS || S > MAX_SPHERES) {
        for (int64_t i = 0; i < n; i++) unresolved[i] = 1;
        stats[1] += n;
        return;
    }
    if (leaf < 1) leaf = 1;
    group_radii(r, groups, G, dref, Rg0);
    Swept sw = {M, sjoint, scentre, aloc, h, dof, buf, have, grow, hg};
    int64_t top = 0;
    if (n > 0) {
        stack[0] = 0;
        stack[1] = n - 1;
        top = 1;
    }
    while (top > 0) {
        top--;
        const int64_t lo = stack[2 * top], hi = stack[2 * top + 1];
        Hc[0] = 0.0;
        for (int64_t j = 0; j < dof; j++) {
            double mn = Q[lo * dof + j], mx = mn;
            for (int64_t i = lo + 1; i <= hi; i++) {
                const double v = Q[i * dof + j];
                if (v < mn) mn = v;
                if (v > mx) mx = v;
            }
            mid[j] = 0.5 * (mn + mx);
            h[j] = 0.5 * (mx - mn);
            Hc[j + 1] = Hc[j] + h[j]; /* prefix sums of h */
        }
        stats[0] += 1;
        joint_placements(mid, dof, axes, points, oMi0, M);
        for (int64_t k = 0; k < S; k++) have[k] = hg[k] = 0;
        /* each group's bound: the reference's growth, and a member's at most that plus H dref */
        for (int64_t g = 0; g < G; g++) {
            const int64_t ref = groups[3 * g + 2];
            const int64_t sj = sjoint[ref] < dof ? sjoint[ref] : dof;
            const double H = Hc[sj];
            double m = 0.0;
            for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++)
                if (dref[k] * (1.0 + H) + r[k] > m) m = dref[k] * (1.0 + H) + r[k];
            Rg[g] = m + (H > 0.0 ? swept_grow_full(&sw, ref) : 0.0) + margin;
        }
        int code = 0; /* 0 apart, 1 a grown sphere may touch, 2 a sphere at m itself may */
        for (int64_t b = 0; b < B && !code; b++) {
            const double *Rb = bR + 9 * b, *pb = bp + 3 * b, *hb = bh + 3 * b;
            for (int64_t g = 0; g < G && !code; g++) {
                const int64_t ref = groups[3 * g + 2];
                if (!bmask[b * S + ref]) continue;
                if (!(box_distance(swept_centre(&sw, ref), Rb, pb, hb) < Rg[g])) continue;
                for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++) {
                    if (!bmask[b * S + k]) continue;
                    const double d = box_distance(swept_centre(&sw, k), Rb, pb, hb);
                    if (d < r[k] + swept_grow_full(&sw, k) + margin) {
                        code = d < r[k] ? 2 : 1;
                        break;
                    }
                }
            }
        }
        for (int64_t e = 0; e < Cn && !code; e++) {
            for (int64_t g = 0; g < G && !code; g++) {
                const int64_t ref = groups[3 * g + 2];
                if (!cmask[e * S + ref]) continue;
                if (!(cylinder_distance(swept_centre(&sw, ref), cp + 3 * e, crad[e], chalf[e]) < Rg[g])) continue;
                for (int64_t k = groups[3 * g]; k < groups[3 * g + 1]; k++) {
                    if (!cmask[e * S + k]) continue;
                    const double d = cylinder_distance(swept_centre(&sw, k), cp + 3 * e, crad[e], chalf[e]);
                    if (d < r[k] + swept_grow_full(&sw, k) + margin) {
                        code = d < r[k] ? 2 : 1;
                        break;
                    }
                }
            }
        }
        for (int64_t p = 0; p < P && !code; p++) {
            const int64_t gi = pairs[2 * p], gj = pairs[2 * p + 1];
            const int64_t ji = sjoint[groups[3 * gi + 2]], jj = sjoint[groups[3 * gj + 2]];
            const int64_t gm = ji < jj ? gj : gi, gf = ji < jj ? gi : gj; /* the grown group, the other */
            const int64_t j0 = ji < jj ? ji : jj;
            const int64_t refm = groups[3 * gm + 2];
            const int64_t sjm = sjoint[refm] < dof ? sjoint[refm] : dof;
            const double H = (ji != jj && j0 < sjm) ? Hc[sjm] - Hc[j0] : 0.0;
            double Rm = 0.0;
            for (int64_t k = groups[3 * gm]; k < groups[3 * gm + 1]; k++)
                if (dref[k] * (1.0 + H) + r[k] > Rm) Rm = dref[k] * (1.0 + H) + r[k];
            if (H > 0.0) Rm += swept_grow(&sw, refm, j0);
            const double *ci = swept_centre(&sw, refm), *cj = swept_centre(&sw, groups[3 * gf + 2]);
            const double ex = ci[0] - cj[0], ey = ci[1] - cj[1], ez = ci[2] - cj[2];
            const double RR = Rm + margin + Rg0[gf];
            if (!(ex * ex + ey * ey + ez * ez < RR * RR)) continue;
            for (int64_t k = groups[3 * gm]; k < groups[3 * gm + 1]; k++)
                rel[k] = (H > 0.0 ? swept_grow(&sw, k, j0) : 0.0) + margin;
            for (int64_t a = groups[3 * gm]; a < groups[3 * gm + 1] && !code; a++) {
                const double *ca = swept_centre(&sw, a);
                for (int64_t bb = groups[3 * gf]; bb < groups[3 * gf + 1]; bb++) {
                    const double *cb = swept_centre(&sw, bb);
                    const double dx = ca[0] - cb[0], dy = ca[1] - cb[1], dz = ca[2] - cb[2];
                    const double d2 = dx * dx + dy * dy + dz * dz, rr = r[a] + r[bb] + rel[a];
                    if (d2 < rr * rr) {
                        code = d2 < (r[a] + r[bb]) * (r[a] + r[bb]) ? 2 : 1;
                        break;
                    }
                }
            }
        }
        if (!code) continue;
        const int64_t size = hi - lo + 1;
        if (size <= leaf || (code == 2 && size <= hit_leaf) || top + 2 > 128) {
            for (int64_t i = lo; i <= hi; i++) unresolved[i] = 1;
            stats[1] += size;
            continue;
        }
        const int64_t m = lo + (hi - lo) / 2; /* the first half on top: tested first */
        stack[2 * top] = m + 1;
        stack[2 * top + 1] = hi;
        stack[2 * top + 2] = lo;
        stack[2 * top + 3] = m;
        top += 2;
    }
}

/* ---- The exact engine's flagged pairs proven apart before coal (exact/evaluator.py, _all_free) ---- */

/* One solid hull of a pair: its points V (nv, 3) in its geometry frame, their vertex graph (noff, nbr;
 * local indices) and the vertex its hill climbing starts from (updated). */
typedef struct {
    const double *V;
    const int64_t *noff, *nbr;
    int64_t start;
} HullSide;

/* The vertex of h with the largest d . v (hull_vertex_climb from h->start, updated). */
static const double *hull_climb(HullSide *h, const double *d) {
    return h->V + 3 * hull_vertex_climb(h->V, h->noff, h->nbr, &h->start, d);
}

/* Two solid hulls a and b, in a's geometry frame: a point x_b of b's frame is R x_b + t there (R 3 x 3
 * row-major, a_R_b, t: a_p_b). */
typedef struct {
    HullSide a, b;
    double R[9], t[3];
} HullPair;

/* The support point along d (a's frame) of the Minkowski difference a - b. */
static void hullpair_support(HullPair *p, const double *d, double *out) {
    const double *va = hull_climb(&p->a, d);
    const double *R = p->R;
    const double db[3] = {-(R[0] * d[0] + R[3] * d[1] + R[6] * d[2]), -(R[1] * d[0] + R[4] * d[1] + R[7] * d[2]),
                          -(R[2] * d[0] + R[5] * d[1] + R[8] * d[2])}; /* R^T (-d): b's frame */
    const double *vb = hull_climb(&p->b, db);
    for (int a = 0; a < 3; a++) out[a] = va[a] - (R[3 * a] * vb[0] + R[3 * a + 1] * vb[1] + R[3 * a + 2] * vb[2] + p->t[a]);
}

/* GJK between the two hulls of p (the loop of gjk(), with hullpair_support): 1 where a support plane
 * separates them by more than eps (its normal into sep, or NULL), 2 where a tetrahedron of the
 * difference's support points holds the origin (they overlap), 0 where neither is shown (the origin near
 * the boundary, no progress). */
static int gjk_hullpair(HullPair *p, double eps, double *sep) {
    double S[4][3], d[3];
    const double *a0 = p->a.V + 3 * p->a.start, *b0 = p->b.V + 3 * p->b.start, *R = p->R;
    for (int a = 0; a < 3; a++) d[a] = a0[a] - (R[3 * a] * b0[0] + R[3 * a + 1] * b0[1] + R[3 * a + 2] * b0[2] + p->t[a]);
    if (!(dot3(d, d) > 1e-24)) d[0] = 1.0, d[1] = 0.0, d[2] = 0.0;
    hullpair_support(p, d, S[0]);
    int n = 1;
    d[0] = -S[0][0], d[1] = -S[0][1], d[2] = -S[0][2];
    for (int it = 0; it < 64; it++) {
        const double dn = sqrt(dot3(d, d));
        if (!(dn > 1e-14)) return 0;
        double a[3];
        hullpair_support(p, d, a);
        const int k = gjk_push(S, &n, a, d, dn, eps, sep);
        if (k >= 0) return k;
        const int r = gjk_simplex(S, &n, d, 0.0); /* 2: they overlap (coal decides) */
        if (r >= 0) return r;
    }
    return 0;
}

/* The coal pairs ids[n, 0 .. count[n]) (indices into the checker's pair list) of configurations q (N, dof)
 * that the sphere prefilter could not prove apart, each proven apart by more than eps (m) where it can
 * be and then dropped (the rest kept in order, count[n] lowered; count[n] <= 0 untouched): a pair of
 * kind ptype[p] 0 (the arm's hull pa[p] against a box: pR (9, base_R_box, row-major), pp its centre,
 * phalf its half sizes, all (P, ..) in the arm base frame), 1 (against a cylinder about pR's third
 * column, phalf = (radius, half height)) or 2 (hull pa[p] against hull pb[p]); -1 kept for coal (a mesh,
 * a point cloud, a hull that is not a solid). The hulls: L of them, hull l on joint ljoint[l] at lplace[l]
 * (3 x 4, joint_T_geom), its points spoints[soff[l] .. soff[l + 1]) and vertex graph (snoff, snbr), as
 * body_codes' Solid, its polytope's bounding sphere bsph[l] (centre, radius: it holds the hull). The
 * proof: the bounding spheres apart (a hull's from the primitive, or the two hulls'), or a direction
 * whose support plane separates the two (GJK's test), the one that proved the pair apart last first
 * (pdir (P, 3), updated; zero: none), then GJK from the hull vertices pstart (P, 2) (updated); each is
 * a proof whatever the hints hold. Where GJK finds a pair overlapping, the call ends: that configuration's
 * other pairs and the later configurations keep their lists (the caller checks the configurations in
 * order and stops at the first collision coal finds: the proofs after it would be work for nothing).
 * stats (4,): adds the pairs tested, those proven apart, those of them the bounding spheres or the last
 * direction proved (no GJK), and the calls ended by an overlap. */
void ers_pairs_apart(const double *q, int64_t N, int64_t dof, int64_t *count, int64_t *ids, int64_t Kmax,
                     const double *axes, const double *points, const double *oMi0, int64_t L, const int64_t *ljoint,
                     const double *lplace, const double *bsph, const double *spoints, const int64_t *soff,
                     const int64_t *snoff, const int64_t *snbr, int64_t P, const int64_t *ptype, const int64_t *pa,
                     const int64_t *pb, const double *pR, const double *pp, const double *phalf, int64_t *pstart,
                     double *pdir, double eps, int64_t *stats) {
    double M[64][12], T[64][12];
    uint8_t placed[64];
    int overlap = 0; /* GJK found a pair overlapping: coal will find the configuration colliding */
    if (dof + 1 > 64 || L > 64) return; /* nothing proven: coal checks every pair */
    for (int64_t n = 0; n < N; n++) {
        const int64_t c = count[n];
        if (c <= 0) continue;
        int64_t *row = ids + n * Kmax, kept = 0;
        int have_M = 0;
        for (int64_t l = 0; l < L; l++) placed[l] = 0;
        for (int64_t m = 0; m < c; m++) {
            const int64_t p = row[m];
            const int64_t kind = (p >= 0 && p < P) ? ptype[p] : -1;
            int apart = 0;
            if (kind >= 0) {
                const int64_t la = pa[p], lb = kind == 2 ? pb[p] : la;
                if (la < 0 || la >= L || lb < 0 || lb >= L || soff[la + 1] == soff[la] || soff[lb + 1] == soff[lb]) {
                    row[kept++] = p;
                    continue;
                }
                if (!have_M) {
                    joint_placements(q + n * dof, dof, axes, points, oMi0, M);
                    have_M = 1;
                }
                const int64_t ls[2] = {la, lb};
                for (int s = 0; s < 2; s++) { /* T[l] = M[joint] lplace[l]: base_T_geom */
                    const int64_t l = ls[s];
                    if (placed[l]) continue;
                    const double *J = M[ljoint[l]], *Pl = lplace + 12 * l;
                    for (int a = 0; a < 3; a++)
                        for (int b = 0; b < 4; b++) {
                            double acc = J[a * 4] * Pl[b] + J[a * 4 + 1] * Pl[4 + b] + J[a * 4 + 2] * Pl[8 + b];
                            if (b == 3) acc += J[a * 4 + 3];
                            T[l][a * 4 + b] = acc;
                        }
                    placed[l] = 1;
                }
                stats[0] += 1;
                const double *R = T[la];
                double *dir = pdir + 3 * p;
                const int have_dir = dir[0] != 0.0 || dir[1] != 0.0 || dir[2] != 0.0;
                if (kind <= 1) {
                    /* the obstacle in the hull's geometry frame: centre R^T (po - t), axes R^T Ro (as hull_code) */
                    const double *Ro = pR + 9 * p, *po = pp + 3 * p;
                    double pc[3], A[9];
                    const double e0 = po[0] - R[3], e1 = po[1] - R[7], e2 = po[2] - R[11];
                    for (int a = 0; a < 3; a++) {
                        pc[a] = R[a] * e0 + R[4 + a] * e1 + R[8 + a] * e2;
                        for (int k = 0; k < 3; k++) A[a * 3 + k] = R[a] * Ro[k] + R[4 + a] * Ro[3 + k] + R[8 + a] * Ro[6 + k];
                    }
                    GjkPair gp = {spoints + 3 * soff[la], pc, A, phalf + 3 * p, snoff + soff[la], snbr, pstart[2 * p],
                                  kind};
                    /* the polytope's bounding sphere, in the primitive's frame: centre A^T (b - pc) */
                    const double *bs = bsph + 4 * la;
                    const double w[3] = {bs[0] - pc[0], bs[1] - pc[1], bs[2] - pc[2]};
                    double u[3], acc = 0.0;
                    for (int k = 0; k < 3; k++) u[k] = fabs(A[k] * w[0] + A[3 + k] * w[1] + A[6 + k] * w[2]);
                    const double *hf = phalf + 3 * p;
                    if (kind == 0) {
                        for (int k = 0; k < 3; k++)
                            if (u[k] > hf[k]) acc += (u[k] - hf[k]) * (u[k] - hf[k]);
                    } else {
                        const double dr = hypot(u[0], u[1]) - hf[0], dz = u[2] - hf[1];
                        if (dr > 0.0) acc += dr * dr;
                        if (dz > 0.0) acc += dz * dz;
                    }
                    apart = sqrt(acc) > bs[3] + eps;
                    if (!apart && have_dir) apart = gjk_direction_separates(&gp, dir, eps);
                    if (apart) {
                        stats[2] += 1;
                    } else {
                        const int g = gjk(&gp, eps, 0.0, dir);
                        apart = g == 1;
                        overlap = g == 2;
                    }
                    pstart[2 * p] = gp.start;
                } else {
                    /* hull b in a's frame: a_R_b = Ra^T Rb, a_p_b = Ra^T (tb - ta) */
                    const double *Rb = T[lb];
                    HullPair hp;
                    hp.a = (HullSide){spoints + 3 * soff[la], snoff + soff[la], snbr, pstart[2 * p]};
                    hp.b = (HullSide){spoints + 3 * soff[lb], snoff + soff[lb], snbr, pstart[2 * p + 1]};
                    const double e0 = Rb[3] - R[3], e1 = Rb[7] - R[7], e2 = Rb[11] - R[11];
                    for (int a = 0; a < 3; a++) {
                        hp.t[a] = R[a] * e0 + R[4 + a] * e1 + R[8 + a] * e2;
                        for (int k = 0; k < 3; k++)
                            hp.R[a * 3 + k] = R[a] * Rb[k] + R[4 + a] * Rb[4 + k] + R[8 + a] * Rb[8 + k];
                    }
                    /* the two bounding spheres (centres placed in the base frame) */
                    const double *ba = bsph + 4 * la, *bb = bsph + 4 * lb;
                    double ca[3], cb[3];
                    place_point(R, ba, ca);
                    place_point(Rb, bb, cb);
                    const double dx = ca[0] - cb[0], dy = ca[1] - cb[1], dz = ca[2] - cb[2];
                    const double rr = ba[3] + bb[3] + eps;
                    apart = dx * dx + dy * dy + dz * dz > rr * rr;
                    if (!apart && have_dir) {
                        const double dn = sqrt(dot3(dir, dir));
                        double s[3];
                        hullpair_support(&hp, dir, s);
                        apart = dot3(s, dir) < -eps * dn;
                    }
                    if (apart) {
                        stats[2] += 1;
                    } else {
                        const int g = gjk_hullpair(&hp, eps, dir);
                        apart = g == 1;
                        overlap = g == 2;
                    }
                    pstart[2 * p] = hp.a.start;
                    pstart[2 * p + 1] = hp.b.start;
                }
            }
            if (apart)
                stats[1] += 1;
            else
                row[kept++] = p;
            if (overlap) { /* this configuration's other pairs, and the later configurations, left to coal */
                for (int64_t r = m + 1; r < c; r++) row[kept++] = row[r];
                break;
            }
        }
        count[n] = kept;
        if (overlap) {
            stats[3] += 1;
            return;
        }
    }
}

/* The searched redundant joint's IK rows (arm/ik.py, ArmIK._verified; its NumPy code is the twin). q (N, dof),
 * rad, EAIK's rows, in place: each joint wrapped into its limits lo, hi as ArmIK._into_limits does (wide[j]
 * 1: a joint of range >= 2 pi, shifted by multiples of two_pi to the value nearest ref[j]; else into
 * [lo, lo + two_pi), or the shift below within lim_tol of lo; within lim_tol beyond a limit: clamped onto
 * it), then joint vj set to v[n / per] (the searched value of row n's pose) and joints fj[f] to fv[f] (F
 * locked ones). mask (N,): -1 where the raw row is not finite, else a bit per limit the row is beyond
 * (below lo - 1e-12: 1 << j, above hi + 1e-12: 1 << (dof + j)). A row within every limit is verified by
 * forward kinematics (axes, points, oMi0 as ers_joint_placements) against its pose T (N / per, 4, 4): ok
 * 1 where the position is within tol_p (m) and the rotation's Frobenius distance within tol_R (NumPy's
 * norms: the same order of sums), else its mask -1. err (N, 2) or NULL: those two distances of the
 * verified rows (untouched for the others), for the tests. The same arithmetic as the NumPy code. */
void ers_ik_rows(double *q, int64_t N, int64_t dof, int64_t per, const double *lo, const double *hi,
                 const double *ref, const uint8_t *wide, double two_pi, double lim_tol, int64_t vj,
                 const double *v, const int64_t *fj, const double *fv, int64_t F, const double *T,
                 const double *axes, const double *points, const double *oMi0, double tol_p, double tol_R,
                 int64_t *mask, uint8_t *ok, double *err) {
    double M[64][12];
    if (dof + 1 > 64 || 2 * dof > 62 || per < 1) return;
    for (int64_t n = 0; n < N; n++) {
        double *qn = q + n * dof;
        const int64_t pose = n / per;
        int finite = 1;
        for (int64_t j = 0; j < dof; j++) {
            const double x = qn[j];
            if (!isfinite(x)) finite = 0;
            double out;
            if (wide[j]) {
                out = x + two_pi * rint((ref[j] - x) / two_pi);
                if (out < lo[j]) out = out + two_pi;
                if (out > hi[j]) out = out - two_pi;
            } else {
                double mod = fmod(x - lo[j], two_pi); /* NumPy's float remainder (npy_divmod) */
                if (mod) {
                    if ((two_pi < 0) != (mod < 0)) mod += two_pi;
                } else {
                    mod = copysign(0.0, two_pi);
                }
                out = lo[j] + mod;
                if ((out > hi[j] + lim_tol) && (out - two_pi >= lo[j] - lim_tol)) out = out - two_pi;
            }
            if ((out >= lo[j] - lim_tol) && (out <= hi[j] + lim_tol)) {
                if (out < lo[j]) out = lo[j];
                else if (out > hi[j]) out = hi[j];
            }
            qn[j] = out;
        }
        if (vj >= 0) qn[vj] = v[pose];
        for (int64_t f = 0; f < F; f++) qn[fj[f]] = fv[f];
        if (!finite) {
            mask[n] = -1;
            ok[n] = 0;
            continue;
        }
        int64_t bits = 0;
        for (int64_t j = 0; j < dof; j++) {
            if (qn[j] < lo[j] - 1e-12) bits += (int64_t)1 << j;
            if (qn[j] > hi[j] + 1e-12) bits += (int64_t)1 << (dof + j);
        }
        mask[n] = bits;
        ok[n] = 0;
        if (bits) continue;
        joint_placements(qn, dof, axes, points, oMi0, M);
        const double *E = M[dof], *Tp = T + pose * 16;
        double s[9];
        for (int a = 0; a < 3; a++) {
            const double d = E[a * 4 + 3] - Tp[a * 4 + 3];
            s[a] = d * d;
        }
        const double ep = sqrt((s[0] + s[1]) + s[2]);
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                const double d = E[a * 4 + b] - Tp[a * 4 + b];
                s[a * 3 + b] = d * d;
            }
        /* NumPy's pairwise sum of 9: eight accumulators, then the ninth */
        const double eR = sqrt((((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))) + s[8]);
        if (err != NULL) {
            err[2 * n] = ep;
            err[2 * n + 1] = eR;
        }
        ok[n] = (ep < tol_p) && (eR < tol_R);
        if (!ok[n]) mask[n] = -1;
    }
}

/* Approaches followed along one IK column (exact/evaluator.py, CellEvaluator.approach_configs_of; its NumPy
 * code is the twin): Q (steps, nb, dof) rad, ok (steps, nb) 1 where a branch is a solution, start (B,)
 * branches at step 0. out (B, steps, dof): each start's configurations, step 0 its own, then at each step
 * the solution nearest the configuration before (Euclidean: the squares summed joint by joint in order,
 * as NumPy reduces fewer than 8; the first of equals, a NaN distance first, as argmin), alive (B,) 0 where
 * a step's nearest is farther than limit (rad; its rows after that step are not written). Returns 0, or
 * -1 where a step has no solution (every approach breaks; nothing else written). dof at most 7. */
int64_t ers_follow_approaches(const double *Q, const uint8_t *ok, int64_t steps, int64_t nb, int64_t dof,
                              const int64_t *start, int64_t B, double limit, double *out, uint8_t *alive) {
    if (dof > 7 || dof < 1) return -2;
    for (int64_t s = 1; s < steps; s++) {
        int64_t any = 0;
        for (int64_t c = 0; c < nb && !any; c++) any = ok[s * nb + c];
        if (!any) return -1;
    }
    for (int64_t i = 0; i < B; i++) {
        double *o = out + i * steps * dof;
        const double *q0 = Q + start[i] * dof;
        for (int64_t j = 0; j < dof; j++) o[j] = q0[j];
        alive[i] = 1;
        for (int64_t s = 1; s < steps; s++) {
            const double *prev = o + (s - 1) * dof;
            const double *Qs = Q + s * nb * dof;
            const uint8_t *oks = ok + s * nb;
            int64_t best_c = -1;
            double best = 0.0;
            for (int64_t c = 0; c < nb; c++) {
                if (!oks[c]) continue;
                const double *qc = Qs + c * dof;
                double acc = 0.0;
                for (int64_t j = 0; j < dof; j++) {
                    const double d = qc[j] - prev[j];
                    acc = j ? acc + d * d : d * d;
                }
                const double dist = sqrt(acc);
                if (best_c < 0) {
                    best_c = c;
                    best = dist;
                    if (isnan(best)) break;
                } else if (isnan(dist)) {
                    best_c = c;
                    best = dist;
                    break;
                } else if (dist < best) {
                    best_c = c;
                    best = dist;
                }
            }
            if (best > limit) {
                alive[i] = 0;
                break;
            }
            const double *qb = Qs + best_c * dof;
            for (int64_t j = 0; j < dof; j++) o[s * dof + j] = qb[j];
        }
    }
    return 0;
}

/* Which of the hand's sweep columns cand[0 .. nc) a vertical prism obstacle meets (blocking/hand.py,
 * hand_blocked): column k's points are xy (.., 2), z (..) at start[k] .. end[k], sorted by z within the
 * column; a point meets the obstacle where z + dz <= top and (x, y) = xy - (rx, ry) is inside it: a box
 * (kind 0, yaw cosine c and sine s, half sizes hx, hy: |c x + s y| <= hx and |-s x + c y| <= hy) or an
 * upright cylinder (kind 1: x^2 + y^2 <= r2). hit[n] = 1 where column cand[n] has such a point. The
 * arithmetic of the NumPy code, point by point; a column stops at its first point that meets the
 * obstacle, or at its first too high (z sorted: every later one is higher). */
void ers_hand_columns(const double *xy, const double *z, const int64_t *start, const int64_t *end,
                      const int64_t *cand, int64_t nc, int64_t kind, double rx, double ry, double c, double s,
                      double hx, double hy, double r2, double dz, double top, uint8_t *hit) {
    for (int64_t n = 0; n < nc; n++) {
        const int64_t k = cand[n];
        uint8_t h = 0;
        for (int64_t i = start[k]; i < end[k] && !h; i++) {
            if (!(z[i] + dz <= top)) break;
            const double x = xy[2 * i] - rx, y = xy[2 * i + 1] - ry;
            if (kind == 0)
                h = fabs(c * x + s * y) <= hx && fabs(-s * x + c * y) <= hy;
            else
                h = x * x + y * y <= r2;
        }
        hit[n] = h;
    }
}
