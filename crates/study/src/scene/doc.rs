//! A scene before it is typed: its document (the value tree that a file,
//! flags, a sweep point or Python describe), edited through typed [`Key`]s
//! and turned into a [`Scene`] by the one parser. Every scene key is
//! settable this way without new code: a sweep's axes, a design's
//! variables and a calibration's parameters all name keys.

use super::{Scene, SceneFile};
use crate::{Error, Result};

/// A scene key: a dotted path into a scene file's tables (`chain.taper`,
/// `omega`, `load.force_kn`, `materials.steel.youngs_modulus_gpa`).
///
/// [`Key::parse`] checks the path's form; whether a scene has the key is
/// the parser's to say when the edited document becomes a scene (an
/// unknown key is an error that lists the known ones).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Key {
    text: String,
}

impl Key {
    /// The key `text` names.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidScene`] for an empty path or an empty part
    /// (`chain..taper`, `.omega`).
    ///
    /// ```
    /// use hertzchain_study::scene::Key;
    /// assert_eq!(Key::parse("chain.taper")?.as_str(), "chain.taper");
    /// assert!(Key::parse("chain..taper").is_err());
    /// # Ok::<(), hertzchain_study::Error>(())
    /// ```
    pub fn parse(text: &str) -> Result<Key> {
        if text.split('.').any(str::is_empty) {
            return Err(Error::InvalidScene {
                message: format!("`{text}` is not a scene key: give a dotted path such as chain.taper or omega"),
            });
        }
        Ok(Key { text: text.to_string() })
    }

    /// The dotted path.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    fn parts(&self) -> impl Iterator<Item = &str> {
        self.text.split('.')
    }
}

impl std::fmt::Display for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// A scene's document: the value tree of a scene file, checked to be a
/// scene when it is read, edited by [`Key`], and typed by
/// [`SceneDoc::scene`].
#[derive(Clone, Debug, PartialEq)]
pub struct SceneDoc {
    tree: toml::Table,
}

impl SceneDoc {
    /// The document of scene text, checked to be a scene (the errors of
    /// [`Scene::parse`]).
    pub fn parse(text: &str) -> Result<SceneDoc> {
        Scene::parse(text)?;
        let tree = toml::from_str(text).map_err(|e| Error::InvalidScene {
            message: e.to_string().trim_end().to_string(),
        })?;
        Ok(SceneDoc { tree })
    }

    /// The document of a value tree (JSON from Python, say), checked to be
    /// a scene.
    pub fn from_table(tree: toml::Table) -> Result<SceneDoc> {
        let doc = SceneDoc { tree };
        doc.scene()?;
        Ok(doc)
    }

    /// The value at `key`, if the document sets it.
    pub fn get(&self, key: &Key) -> Option<&toml::Value> {
        let mut parts = key.parts();
        let mut v = self.tree.get(parts.next()?)?;
        for p in parts {
            v = v.as_table()?.get(p)?;
        }
        Some(v)
    }

    /// [`SceneDoc::get`] by the key's text (`None` for a malformed key).
    pub fn get_str(&self, key: &str) -> Option<&toml::Value> {
        self.get(&Key::parse(key).ok()?)
    }

    /// The number at `key` (an integer read as a real), if the document
    /// sets one there.
    pub fn number(&self, key: &Key) -> Option<f64> {
        self.get(key)
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
    }

    /// Whether the document has a table or value named `name` at its top
    /// level (`force`, `left`).
    pub fn has(&self, name: &str) -> bool {
        self.tree.contains_key(name)
    }

    /// Sets `key` to `value`, creating the tables on its path. Whether a
    /// scene has the key is checked when the document is typed
    /// ([`SceneDoc::scene`]).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidScene`] when the path runs through a value that is
    /// not a table (`chain.taper.x`).
    pub fn set(&mut self, key: &Key, value: toml::Value) -> Result<()> {
        let parts: Vec<&str> = key.parts().collect();
        let mut table = &mut self.tree;
        for (depth, part) in parts[..parts.len() - 1].iter().enumerate() {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(t) => t,
                _ => {
                    return Err(Error::InvalidScene {
                        message: format!(
                            "`{key}`: `{}` is a value, not a table of keys",
                            parts[..=depth].join(".")
                        ),
                    });
                }
            };
        }
        table.insert(parts[parts.len() - 1].to_string(), value);
        Ok(())
    }

    /// [`SceneDoc::set`] by the key's text.
    pub fn set_str(&mut self, key: &str, value: toml::Value) -> Result<()> {
        self.set(&Key::parse(key)?, value)
    }

    /// Removes `key` and returns its value, if the document set it.
    pub fn remove(&mut self, key: &Key) -> Option<toml::Value> {
        let parts: Vec<&str> = key.parts().collect();
        let mut table = &mut self.tree;
        for part in &parts[..parts.len() - 1] {
            table = table.get_mut(*part)?.as_table_mut()?;
        }
        table.remove(parts[parts.len() - 1])
    }

    /// The scene the document describes (the checks of [`Scene::parse`]).
    pub fn scene(&self) -> Result<Scene> {
        self.clone().into_scene()
    }

    /// [`SceneDoc::scene`], consuming the document.
    pub fn into_scene(self) -> Result<Scene> {
        let file: SceneFile =
            toml::Value::Table(self.tree)
                .try_into()
                .map_err(|e: toml::de::Error| Error::InvalidScene {
                    message: e.to_string().trim_end().to_string(),
                })?;
        file.resolve().map_err(|message| Error::InvalidScene { message })
    }

    /// The document as scene-file TOML.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(&self.tree).map_err(|e| Error::InvalidScene { message: e.to_string() })
    }

    /// The value tree (read only).
    pub fn table(&self) -> &toml::Table {
        &self.tree
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_set_and_get_through_the_document() {
        let mut d = SceneDoc::parse("[chain]\nkind = \"tapered\"\ngrains = 5\ntaper = 0.1\n").unwrap();
        let taper = Key::parse("chain.taper").unwrap();
        assert_eq!(d.number(&taper), Some(0.1));
        d.set(&taper, toml::Value::Float(0.05)).unwrap();
        d.set(&Key::parse("load.force_kn").unwrap(), toml::Value::Float(0.01))
            .unwrap();
        let s = d.scene().unwrap();
        assert_eq!(s.chain.grains(), 5);
        assert!(s.chain.load.is_some());
        // A path through a value, and a key no scene has, are refused.
        let e = d
            .set(&Key::parse("chain.taper.x").unwrap(), toml::Value::Float(1.0))
            .unwrap_err();
        assert!(e.to_string().contains("is a value, not a table"), "{e}");
        d.set(&Key::parse("chain.tapr").unwrap(), toml::Value::Float(1.0))
            .unwrap();
        assert!(d.scene().unwrap_err().to_string().contains("tapr"));
        assert!(d.remove(&Key::parse("chain.tapr").unwrap()).is_some());
        assert!(d.scene().is_ok());
    }
}
