//! Scenes: the front half of the lecture's pipeline in front of the core.
//! Meshes ([`mesh`]) are transformed, clipped and rasterized ([`raster`])
//! into 2×2 quads of fragments with perspective-correct varyings; a scene
//! file ([`scene`]) binds materials, lights and the camera to the programs'
//! named registers; [`render`] runs every draw on the core.

pub mod mesh;
pub mod raster;
pub mod render;
pub mod scene;
pub mod screen;
