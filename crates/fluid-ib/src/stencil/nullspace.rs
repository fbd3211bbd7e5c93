//! The null space of a singular operator: its floating (pure-Neumann) components.

use super::{RED_CHUNK, Stencil};

/// Floating (pure-Neumann) connected components of a singular system: the constant on each
/// is in the null space. `comp[i]` is the component of unknown `i` or `u32::MAX`.
#[derive(Debug, Clone, Default)]
pub struct Nullspace {
    /// Component id per unknown, `u32::MAX` for anchored or inactive unknowns.
    pub comp: Vec<u32>,
    /// Number of floating components.
    pub n_comp: usize,
    /// Members per component (counts).
    pub count: Vec<usize>,
}

impl Nullspace {
    /// True if the system is non-singular.
    pub fn is_empty(&self) -> bool {
        self.n_comp == 0
    }

    /// Removes the mean over each floating component (makes a right-hand side compatible or
    /// fixes the free constant of a solution).
    pub fn project(&self, v: &mut [f64]) {
        if self.n_comp == 0 {
            return;
        }
        if self.n_comp == 1 {
            // Deterministic chunked sum over the members.
            let sum: f64 = v
                .chunks(RED_CHUNK)
                .zip(self.comp.chunks(RED_CHUNK))
                .map(|(x, c)| {
                    x.iter()
                        .zip(c)
                        .filter(|(_, c)| **c == 0)
                        .map(|(x, _)| *x)
                        .sum::<f64>()
                })
                .collect::<Vec<f64>>()
                .iter()
                .sum();
            let mean = sum / self.count[0].max(1) as f64;
            v.iter_mut().zip(&self.comp).for_each(|(x, c)| {
                if *c == 0 {
                    *x -= mean;
                }
            });
            return;
        }
        let mut sum = vec![0.0; self.n_comp];
        for (i, &c) in self.comp.iter().enumerate() {
            if c != u32::MAX {
                sum[c as usize] += v[i];
            }
        }
        for c in 0..self.n_comp {
            sum[c] /= self.count[c].max(1) as f64;
        }
        for (i, &c) in self.comp.iter().enumerate() {
            if c != u32::MAX {
                v[i] -= sum[c as usize];
            }
        }
    }

    /// Finds the floating components of `a`: connected sets of active unknowns (through
    /// non-zero links) none of whose rows has a diagonal exceeding its link sum (no Dirichlet
    /// closure and no mass term).
    pub fn find(a: &Stencil) -> Nullspace {
        let n = a.len();
        let mut comp = vec![u32::MAX; n];
        let mut seen = vec![false; n];
        let mut n_comp = 0usize;
        let mut count = Vec::new();
        let mut stack = Vec::new();
        let mut members = Vec::new();
        for s in 0..n {
            if seen[s] || !a.active[s] {
                continue;
            }
            seen[s] = true;
            stack.push(s);
            members.clear();
            let mut anchored = false;
            while let Some(i) = stack.pop() {
                members.push(i);
                let ls = a.link_sum(i);
                if a.diag[i] > ls * (1.0 + 1e-12) + 1e-300 {
                    anchored = true;
                }
                for d in 0..3 {
                    if a.w[d][i] != 0.0 {
                        if let Some(j) = a.up(i, d) {
                            if !seen[j] && a.active[j] {
                                seen[j] = true;
                                stack.push(j);
                            }
                        }
                    }
                    if let Some(j) = a.down(i, d) {
                        if a.w[d][j] != 0.0 && !seen[j] && a.active[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
            }
            if !anchored {
                for &i in &members {
                    comp[i] = n_comp as u32;
                }
                count.push(members.len());
                n_comp += 1;
            }
        }
        Nullspace {
            comp,
            n_comp,
            count,
        }
    }
}
