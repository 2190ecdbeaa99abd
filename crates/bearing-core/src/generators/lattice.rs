//! Lattices (2-D and 3-D, braced) and rings with chords.

use super::*;

/// Where [`lattice_2d_with`] and [`lattice_3d_with`] put the leaders. Any two leaders at
/// distinct positions make `B_ff` of these bearing-rigid lattices nonsingular (see the
/// module's header), so every placement here satisfies Assumption 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LatticeLeaders {
    /// Two opposite corners, agents `0` and `n - 1`. Every follower is far from a leader:
    /// `lambda_min(B_ff)` and `lambda_min(L_ff)` fall like `1 / n` in the plane.
    #[default]
    Corners,
    /// One leader per block of `k` agents along each axis (`k x k`, or `k x k x k`): the
    /// lattice is cut into blocks starting at the origin, the last block along an axis of
    /// `m` agents holding the remaining `m - k floor((m - 1) / k)`, and each block's leader
    /// sits at its centre, coordinate `start + (side - 1) / 2` (rounded down) on each axis.
    /// That is `prod_axes ceil(m / k)` leaders; when a single block covers the lattice the
    /// far corner `n - 1` is a leader too (Assumption 1 needs two). Every follower is then
    /// within `k` steps of a leader and `lambda_min(L_ff)`, `lambda_min(B_ff)` are bounded
    /// below independently of `n`. `k >= 2` (`k = 1` would leave no follower).
    Spaced(usize),
}

impl LatticeLeaders {
    fn validate(self) -> Result<()> {
        match self {
            LatticeLeaders::Corners => Ok(()),
            LatticeLeaders::Spaced(k) => at_least("leader_spacing", k, 2),
        }
    }

    /// The leaders, ascending, of a lattice with `sides` agents along its axes (`x` first,
    /// numbered row-major with `x` fastest).
    fn place(self, sides: &[usize]) -> Vec<usize> {
        let n: usize = sides.iter().product();
        let k = match self {
            LatticeLeaders::Corners => return vec![0, n - 1],
            LatticeLeaders::Spaced(k) => k,
        };
        // the block centres' coordinates along each axis
        let centres: Vec<Vec<usize>> = sides
            .iter()
            .map(|&m| {
                (0..m.div_ceil(k))
                    .map(|b| b * k + (k.min(m - b * k) - 1) / 2)
                    .collect()
            })
            .collect();
        // row-major with x fastest: fold the axes from the slowest (last) to the fastest
        let mut leaders = vec![0usize];
        for axis in (0..sides.len()).rev() {
            leaders = leaders
                .iter()
                .flat_map(|&base| centres[axis].iter().map(move |&c| base * sides[axis] + c))
                .collect();
        }
        if leaders.len() == 1 {
            leaders.push(n - 1);
        }
        leaders
    }
}

/// An `nx x ny` grid with unit cells of side `spacing`: edges along both axes and the diagonal
/// `(x, y) - (x + 1, y + 1)` of every cell, so `nx ny` agents and
/// `(nx - 1) ny + nx (ny - 1) + (nx - 1)(ny - 1)` edges. Triangulated, hence bearing rigid;
/// leaders at the corners `(0, 0)` and `(nx - 1, ny - 1)` (agents `0` and `n - 1`; other
/// placements: [`lattice_2d_with`]).
///
/// Agent `y nx + x` sits at `spacing (x, y)` (row-major, `x` fastest): every neighbour is
/// within `nx + 1` in numbering. `nx, ny >= 2`.
pub fn lattice_2d(nx: usize, ny: usize, spacing: f64) -> Result<Generated> {
    lattice_2d_with(nx, ny, spacing, LatticeLeaders::Corners)
}

/// [`lattice_2d`] with the leaders placed by `leaders` (see [`LatticeLeaders`]).
pub fn lattice_2d_with(
    nx: usize,
    ny: usize,
    spacing: f64,
    leaders: LatticeLeaders,
) -> Result<Generated> {
    at_least("nx", nx, 2)?;
    at_least("ny", ny, 2)?;
    positive("spacing", spacing)?;
    leaders.validate()?;
    let n = agent_count("(nx, ny)", &[nx, ny])?;
    let m = (nx - 1) * ny + nx * (ny - 1) + (nx - 1) * (ny - 1);
    edge_count("(nx, ny)", m)?;
    resolvable("spacing", spacing, (nx.max(ny) - 1) as f64 * spacing)?;
    let mut positions = Vec::with_capacity(2 * n);
    let mut edges = Vec::with_capacity(m);
    for y in 0..ny {
        for x in 0..nx {
            let a = y * nx + x;
            positions.extend([x as f64 * spacing, y as f64 * spacing]);
            if x + 1 < nx {
                edges.push((a, a + 1));
            }
            if y + 1 < ny {
                edges.push((a, a + nx));
            }
            if x + 1 < nx && y + 1 < ny {
                edges.push((a, a + nx + 1));
            }
        }
    }
    Ok(Generated {
        positions,
        dim: 2,
        edges,
        leaders: leaders.place(&[nx, ny]),
    })
}

/// An `nx x ny x nz` grid with cubic cells of side `spacing`: edges along the three axes and
/// one diagonal on every face (`(x, y, z)` to `(x+1, y+1, z)`, `(x+1, y, z+1)`, `(x, y+1, z+1)`,
/// as in `problems::lattice_3d`). Every face is two triangles and triangles sharing an edge
/// are rigid together, so the lattice is bearing rigid and two leaders suffice: the corners
/// `(0, 0, 0)` and `(nx - 1, ny - 1, nz - 1)` (agents `0` and `n - 1`; other placements:
/// [`lattice_3d_with`]).
///
/// Agent `(z ny + y) nx + x` sits at `spacing (x, y, z)` (row-major, `x` fastest).
/// `nx, ny, nz >= 2`.
pub fn lattice_3d(nx: usize, ny: usize, nz: usize, spacing: f64) -> Result<Generated> {
    lattice_3d_with(nx, ny, nz, spacing, LatticeLeaders::Corners)
}

/// [`lattice_3d`] with the leaders placed by `leaders` (see [`LatticeLeaders`]).
pub fn lattice_3d_with(
    nx: usize,
    ny: usize,
    nz: usize,
    spacing: f64,
    leaders: LatticeLeaders,
) -> Result<Generated> {
    at_least("nx", nx, 2)?;
    at_least("ny", ny, 2)?;
    at_least("nz", nz, 2)?;
    positive("spacing", spacing)?;
    leaders.validate()?;
    let n = agent_count("(nx, ny, nz)", &[nx, ny, nz])?;
    let axes = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1);
    let faces = (nx - 1) * (ny - 1) * nz + (nx - 1) * ny * (nz - 1) + nx * (ny - 1) * (nz - 1);
    edge_count("(nx, ny, nz)", axes + faces)?;
    resolvable(
        "spacing",
        spacing,
        (nx.max(ny).max(nz) - 1) as f64 * spacing,
    )?;
    let id = |x: usize, y: usize, z: usize| (z * ny + y) * nx + x;
    let mut positions = Vec::with_capacity(3 * n);
    let mut edges = Vec::with_capacity(axes + faces);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let a = id(x, y, z);
                positions.extend([x as f64 * spacing, y as f64 * spacing, z as f64 * spacing]);
                let (px, py, pz) = (x + 1 < nx, y + 1 < ny, z + 1 < nz);
                if px {
                    edges.push((a, id(x + 1, y, z)));
                }
                if py {
                    edges.push((a, id(x, y + 1, z)));
                }
                if pz {
                    edges.push((a, id(x, y, z + 1)));
                }
                if px && py {
                    edges.push((a, id(x + 1, y + 1, z)));
                }
                if px && pz {
                    edges.push((a, id(x + 1, y, z + 1)));
                }
                if py && pz {
                    edges.push((a, id(x, y + 1, z + 1)));
                }
            }
        }
    }
    Ok(Generated {
        positions,
        dim: 3,
        edges,
        leaders: leaders.place(&[nx, ny, nz]),
    })
}

/// A regular `n`-gon of circumradius `radius` (agent `a` at angle `2 pi a / n`), each agent
/// joined to its next `chords` neighbours around the ring: `n chords` edges, or
/// `n (chords - 1) + n / 2` when `2 chords = n` (the diameters counted once).
///
/// With `chords >= 2` the triangles `(a, a+1, a+2)` form a chain sharing edges, so the ring is
/// bearing rigid; leaders are agents `0` and `n / 2` (opposite, not adjacent on the polygon).
/// A plain cycle (`chords = 1`) is flexible: there every even agent is a leader, so that each
/// follower sits between two leaders and is fixed by its two bearings.
/// `n >= 3`, `1 <= chords <= n / 2`.
pub fn ring(n: usize, radius: f64, chords: usize) -> Result<Generated> {
    at_least("n", n, 3)?;
    if n > MAX_AGENTS {
        return Err(CoreError::invalid(
            "n",
            format!("{n}; expected at most {MAX_AGENTS}"),
        ));
    }
    if chords == 0 || 2 * chords > n {
        return Err(CoreError::invalid(
            "chords",
            format!(
                "{chords} for n = {n}; expected 1 <= chords <= n / 2 = {} (more would repeat \
                 edges)",
                n / 2
            ),
        ));
    }
    positive("radius", radius)?;
    let m = if 2 * chords == n {
        n * (chords - 1) + n / 2
    } else {
        n * chords
    };
    edge_count("chords", m)?;
    let side = 2.0 * radius * (std::f64::consts::PI / n as f64).sin();
    resolvable("radius", side, radius)?;
    let step = 2.0 * std::f64::consts::PI / n as f64;
    let positions = (0..n)
        .flat_map(|a| {
            let t = step * a as f64;
            [radius * t.cos(), radius * t.sin()]
        })
        .collect();
    let mut edges = Vec::with_capacity(m);
    for a in 0..n {
        for s in 1..=chords {
            if 2 * s == n && a >= n / 2 {
                continue;
            }
            let b = (a + s) % n;
            edges.push((a.min(b), a.max(b)));
        }
    }
    let leaders = if chords == 1 {
        (0..n).step_by(2).collect()
    } else {
        vec![0, n / 2]
    };
    Ok(Generated {
        positions,
        dim: 2,
        edges,
        leaders,
    })
}
