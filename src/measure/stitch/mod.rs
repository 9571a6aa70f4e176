//! Pieces longer than the view (issue 29): a region cut by the image's border still shows the
//! ends and the sides that are in view. [`ends`] finds them in one frame (sub-pixel, at half
//! height, as lines in belt coordinates); [`join`] joins the leading end seen in some frames and
//! the trailing end seen in later ones by the belt's travel between them (an encoder's, or
//! estimated from the ends' own motion) into one measurement. Pure: heights in, lines out;
//! sightings and travel in, a measurement out.

pub mod ends;
pub mod join;

pub use ends::{EndLine, RegionEnds, SideLines};
pub use join::{EndSighting, JoinError, Stitched, join};
