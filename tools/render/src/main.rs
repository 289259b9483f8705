//! `render`: the command-line front end of the ibl renderer.
fn main() -> anyhow::Result<()> {
    anyhow::bail!("render: the integrator has not landed yet")
}
