//! Plots of results, written as files: strain time histories and bar charts as SVG, the grid
//! of seed 001's FRFs as PNG (plotters; no display needed).

mod plot;
pub use plot::{bars_svg, frf_grid_png, strains_svg};
