mod plot;
pub use plot::{bars_svg, frf_grid_png, strains_svg};
