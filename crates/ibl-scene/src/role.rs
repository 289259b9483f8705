//! Object roles for compositing into a photograph (`[[object]] role`): a synthetic object is
//! rendered, a shadow catcher stands in for a real surface that receives the synthetic
//! objects' shadows, a holdout for a real object that hides them.

use serde::Deserialize;

/// What an object is to the camera (docs/compositing.md). Catchers and holdouts are the
/// *stand-ins* for the photographed scene: both occlude and are seen by synthetic objects as
/// ordinary surfaces; the camera sees neither (the plate shows through), except a catcher's
/// shadow.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// A synthetic object, rendered as usual (the default).
    #[default]
    Visible,
    /// A shadow catcher: invisible to the camera except for the light the synthetic objects
    /// take away from it (its `shadow`).
    Catcher,
    /// A holdout: a cut-out where the camera sees it (alpha 0, the plate's colour).
    Holdout,
}

impl Role {
    /// Whether the object stands in for the photographed scene (a catcher or a holdout).
    #[inline]
    pub fn is_stand_in(self) -> bool {
        self != Role::Visible
    }

    /// The name in a scene file.
    pub fn name(self) -> &'static str {
        match self {
            Role::Visible => "visible",
            Role::Catcher => "catcher",
            Role::Holdout => "holdout",
        }
    }
}
