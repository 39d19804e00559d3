use anyhow::Result;

pub fn run() -> Result<()> {
    println!(
        "{:<18} {:>4} {:>4} {:>6} {:>9} {:>8}",
        "task", "obs", "act", "steps", "dt (s)", "substeps"
    );
    for name in pbrl_sim::task_names() {
        let env = pbrl_sim::make(name)?;
        let s = env.spec();
        println!(
            "{:<18} {:>4} {:>4} {:>6} {:>9} {:>8}",
            s.name,
            s.observation_dim,
            s.action_dim,
            s.episode_length,
            s.control_timestep,
            s.substeps
        );
    }
    Ok(())
}

pub fn algos() -> Result<()> {
    println!("algorithms (--algo):");
    for (name, what) in pbrl::methods::ALGOS {
        println!("  {name:<12} {what}");
    }
    println!(
        "  or backbone+plugin+...: backbones {}, plugins {} (also as backbone=... plugins=[...])",
        pbrl::methods::backbone_names().join(", "),
        pbrl::methods::plugin_names().join(", ")
    );
    println!("presets (--preset):");
    for (name, what) in pbrl::config::PRESETS {
        println!("  {name:<10} {what}");
    }
    println!("scripted teachers (--teacher):");
    for (name, what) in pbrl::preference::teacher::TEACHERS {
        println!("  {name:<10} {what}");
    }
    Ok(())
}
