//! `--crop X0,Y0,X1,Y1`: a pixel window of the full frame (x from the left, y from the top,
//! ends exclusive), rendered with the full frame's sample streams, so its pixels are the full
//! render's and crops tile into it exactly.

use anyhow::{Result, bail};
use ibl_integrator::Crop;

/// Parses `X0,Y0,X1,Y1` (checked against the frame later, once the scene is loaded).
pub fn parse(s: &str) -> Result<Crop> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    let nums: Option<Vec<u32>> = v.iter().map(|x| x.parse().ok()).collect();
    let Some([x0, y0, x1, y1]) = nums.as_deref().and_then(|n| <[u32; 4]>::try_from(n).ok()) else {
        bail!("`{s}` is not X0,Y0,X1,Y1 (four whole numbers of pixels, ends exclusive)");
    };
    if x0 >= x1 || y0 >= y1 {
        bail!("`{s}` holds no pixels: it needs X0 < X1 and Y0 < Y1 (ends are exclusive)");
    }
    Ok(Crop { x0, y0, x1, y1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crops_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse("1, 2,30,40").unwrap(),
            Crop {
                x0: 1,
                y0: 2,
                x1: 30,
                y1: 40
            }
        );
        for bad in ["1,2,3", "1,2,3,4,5", "a,b,c,d", "-1,0,4,4", ""] {
            assert!(
                parse(bad).unwrap_err().to_string().contains("X0,Y0,X1,Y1"),
                "{bad}"
            );
        }
        assert!(
            parse("4,0,4,5")
                .unwrap_err()
                .to_string()
                .contains("no pixels")
        );
    }
}
