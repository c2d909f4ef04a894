//! A TOML file of settings merged over a scenario's ([`SimConfig::with_toml`],
//! `simulate --config`): any field of the config, tables merged key by key.

use super::SimConfig;

/// Why a settings file cannot be applied.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML.
    #[error("{0}")]
    Toml(String),
    /// A key that is no setting, or a value of the wrong type.
    #[error("{0}")]
    Setting(String),
    /// A value outside its range ([`SimConfig::validate`]).
    #[error("{0}")]
    Invalid(String),
}

impl SimConfig {
    /// These settings with the keys of `text` (TOML) merged over them:
    /// tables key by key, other values replaced; unknown keys and wrong
    /// types are [`ConfigError::Setting`], and the result is validated.
    pub fn with_toml(&self, text: &str) -> Result<SimConfig, ConfigError> {
        let over: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::Toml(e.to_string()))?;
        let mut merged =
            toml::Table::try_from(self).map_err(|e| ConfigError::Setting(e.to_string()))?;
        merge(&mut merged, over);
        let cfg: SimConfig = merged
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Setting(e.to_string()))?;
        cfg.validate().map_err(ConfigError::Invalid)?;
        Ok(cfg)
    }
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn keys_merge_and_bad_ones_are_refused() {
        let base = SimConfig::default();
        let c = base
            .with_toml("multipath = false\n[images]\ncolor_noise = 4.0\n")
            .unwrap();
        assert!(!c.multipath);
        assert_eq!(c.images.colour_noise, 4.0);
        // Untouched keys of a merged table keep their values.
        assert_eq!(c.images.ambient, base.images.ambient);
        assert!(matches!(
            base.with_toml("multipath = ["),
            Err(ConfigError::Toml(_))
        ));
        assert!(matches!(
            base.with_toml("no_such_knob = 1\n"),
            Err(ConfigError::Setting(_))
        ));
        assert!(matches!(
            base.with_toml("dwell_s = -1.0\n"),
            Err(ConfigError::Invalid(_))
        ));
    }
}
