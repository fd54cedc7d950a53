/* ----------------------------------------------------------------------
   pastex: particle -> mesh kernel weights for the pore-pressure coupler.

   A plain C entry point (called through ctypes from
   pastex/coupling/mapping.py), compiled into the same shared library as the
   LAMMPS plugin. It computes what KernelMap.weights computes in NumPy, one
   particle at a time: the tensor-product hat kernel of half-width b
   integrated exactly over the intervals of the extended node lists ex, ey,

       w = [F((x_hi - x)/b) - F((x_lo - x)/b)] [same in y],
       F(u) = (1 + u)^2 / 2 (-1 <= u <= 0),  1 - (1 - u)^2 / 2 (0 <= u <= 1),

   then per slot of the extended grid: a cell index (kept), WALL (the mass
   stays: the kept weights are scaled up, by at most max_scale) or OPEN
   (the mass has left).
   Every particle gets exactly mx * my entries (zeros where the kernel
   left the grid), so the output is a CSC matrix with a fixed column length.
------------------------------------------------------------------------- */

#include <algorithm>
#include <cstdint>

namespace {

constexpr std::int64_t OPEN = -2;

inline double hat_cdf(double u)
{
  if (u <= -1.0) return 0.0;
  if (u >= 1.0) return 1.0;
  return u <= 0.0 ? 0.5 * (1.0 + u) * (1.0 + u) : 1.0 - 0.5 * (1.0 - u) * (1.0 - u);
}

// weights of position p on m intervals of nodes[0..n_nodes-1], from the
// first interval the support touches; returns that interval's index, or -1
// if the support reaches past those m intervals (m too small: mass lost)
std::int64_t axis_weights(double p, const double *nodes, std::int64_t n_nodes, double b,
                          std::int64_t m, double *w)
{
  const std::int64_t n = n_nodes - 1;    // intervals
  // first interval: the last node <= p - b (searchsorted 'right' minus one)
  std::int64_t first = std::upper_bound(nodes, nodes + n_nodes, p - b) - nodes - 1;
  first = std::clamp<std::int64_t>(first, 0, n - 1);
  const double inv = 1.0 / b;
  double lo = hat_cdf((nodes[first] - p) * inv);
  for (std::int64_t k = 0; k < m; ++k) {
    const std::int64_t node = std::min(first + k + 1, n);
    const double hi = hat_cdf((nodes[node] - p) * inv);
    w[k] = hi - lo;
    lo = hi;
  }
  if (first + m < n && nodes[first + m] < p + b) return -1;
  return first;
}

}  // namespace

extern "C" {

/* Kernel weights of n particles.

   x, y          positions (n) [length]
   ex, nex       extended x nodes (nex of them: nex - 1 intervals); same for y
   slots         (nex - 1) x (ney - 1) slot table, row-major in x: cell
                 index >= 0, -1 wall (or inactive cell), -2 open boundary
   b             kernel half-width [length]
   max_scale     largest factor the kept weights are scaled up by
   mx, my        entries per particle along x and y
   rows, data    out: (n * mx * my) cell index and weight per entry
   kept, stay    out: (n) kept weight before scaling, share not lost
   Returns 0; 1 if mx or my exceeds 64; 2 if a support reaches past mx
   (my) intervals.  */
int pastex_kernel_weights(std::int64_t n, const double *x, const double *y,
                          const double *ex, std::int64_t nex, const double *ey,
                          std::int64_t ney, const std::int64_t *slots, double b,
                          double max_scale, std::int64_t mx, std::int64_t my, std::int64_t *rows,
                          double *data, double *kept, double *stay)
{
  constexpr std::int64_t MAXW = 64;
  if (mx > MAXW || my > MAXW) return 1;
  double wx[MAXW], wy[MAXW];
  const std::int64_t nyi = ney - 1;
  const std::int64_t m = mx * my;
  for (std::int64_t i = 0; i < n; ++i) {
    const std::int64_t fx = axis_weights(x[i], ex, nex, b, mx, wx);
    const std::int64_t fy = axis_weights(y[i], ey, ney, b, my, wy);
    if (fx < 0 || fy < 0) return 2;
    double sx = 0.0, sy = 0.0;
    for (std::int64_t a = 0; a < mx; ++a) sx += wx[a];
    for (std::int64_t c = 0; c < my; ++c) sy += wy[c];
    double w_keep = 0.0, w_open = 0.0;
    std::int64_t *r = rows + i * m;
    double *d = data + i * m;
    for (std::int64_t a = 0; a < mx; ++a) {
      const std::int64_t ix = std::min(fx + a, nex - 2);
      for (std::int64_t c = 0; c < my; ++c) {
        const std::int64_t iy = std::min(fy + c, ney - 2);
        const std::int64_t s = slots[ix * nyi + iy];
        const double w = wx[a] * wy[c];
        const std::int64_t k = a * my + c;
        if (s >= 0) {
          r[k] = s;
          d[k] = w;
          w_keep += w;
        } else {
          r[k] = 0;
          d[k] = 0.0;
          if (s == OPEN) w_open += w;
        }
      }
    }
    const double share = sx * sy - w_open;
    const double scale = w_keep > 0.0 ? std::min(share / w_keep, max_scale) : 0.0;
    for (std::int64_t k = 0; k < m; ++k) d[k] *= scale;
    kept[i] = w_keep;
    stay[i] = share;
  }
  return 0;
}

}  // extern "C"
