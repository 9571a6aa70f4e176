//! The methods OPC UA clients call, decoded: their input arguments as the model declares
//! them, and what each asks of the line ([`MethodCall`]). Pure: a wrong argument is a
//! status code here, before anything touches the line.

use opcua::types::{DataTypeId, StatusCode, Variant};

use super::model::pascal;
use crate::measurand::{Measurand, PerMeasurand};
use crate::verdict::{MeasurandSpec, Recipe};

/// A method of the model: the object it belongs to, its browse name, its arguments.
#[derive(Debug, Clone, PartialEq)]
pub struct Method {
    pub object: &'static str,
    pub name: &'static str,
    pub inputs: Vec<(String, DataTypeId)>,
    pub outputs: Vec<(String, DataTypeId)>,
}

impl Method {
    /// Its node id's string, `Object.Name`.
    pub fn key(&self) -> String {
        format!("{}.{}", self.object, self.name)
    }
}

/// What a call asks of the line.
#[derive(Debug, Clone, PartialEq)]
pub enum MethodCall {
    /// Take this `result_seq` off the FIFO, as HR 0 does.
    Acknowledge(u16),
    /// Measuring on or off, as HR 2 b1 does.
    SetMeasuring(bool),
    /// Submit a recipe, validated as a whole and applied at the next piece boundary, as
    /// HR 10–20 do.
    SelectRecipe(Recipe),
}

/// Every method of the model.
pub fn methods() -> Vec<Method> {
    let mut recipe_inputs = vec![
        ("Id".to_owned(), DataTypeId::UInt16),
        ("Name".to_owned(), DataTypeId::String),
    ];
    for m in Measurand::ALL {
        recipe_inputs.push((format!("{}NominalMm", pascal(m)), DataTypeId::Double));
        recipe_inputs.push((format!("{}Grade", pascal(m)), DataTypeId::Byte));
    }
    vec![
        Method {
            object: "Results",
            name: "Acknowledge",
            inputs: vec![("Seq".into(), DataTypeId::UInt16)],
            outputs: vec![("Removed".into(), DataTypeId::Boolean)],
        },
        Method {
            object: "Device",
            name: "SetMeasuring",
            inputs: vec![("On".into(), DataTypeId::Boolean)],
            outputs: vec![],
        },
        Method {
            object: "Recipe",
            name: "Select",
            inputs: recipe_inputs,
            outputs: vec![("Status".into(), DataTypeId::String)],
        },
    ]
}

/// Decodes a call of the method `key` ([`Method::key`]) with `args`.
pub fn decode(key: &str, args: &[Variant]) -> Result<MethodCall, StatusCode> {
    match key {
        "Results.Acknowledge" => {
            let [Variant::UInt16(seq)] = args else {
                return Err(argument_error(args, 1));
            };
            Ok(MethodCall::Acknowledge(*seq))
        }
        "Device.SetMeasuring" => {
            let [Variant::Boolean(on)] = args else {
                return Err(argument_error(args, 1));
            };
            Ok(MethodCall::SetMeasuring(*on))
        }
        "Recipe.Select" => decode_recipe(args).map(MethodCall::SelectRecipe),
        _ => Err(StatusCode::BadMethodInvalid),
    }
}

fn argument_error(args: &[Variant], expected: usize) -> StatusCode {
    match args.len() {
        n if n < expected => StatusCode::BadArgumentsMissing,
        n if n > expected => StatusCode::BadTooManyArguments,
        _ => StatusCode::BadTypeMismatch,
    }
}

fn decode_recipe(args: &[Variant]) -> Result<Recipe, StatusCode> {
    let expected = 2 + 2 * Measurand::COUNT;
    if args.len() != expected {
        return Err(argument_error(args, expected));
    }
    let Variant::UInt16(id) = args[0] else {
        return Err(StatusCode::BadTypeMismatch);
    };
    let name = match &args[1] {
        Variant::String(name) => name.as_ref().to_owned(),
        Variant::Empty => String::new(),
        _ => return Err(StatusCode::BadTypeMismatch),
    };
    if name.len() > 64 {
        return Err(StatusCode::BadOutOfRange);
    }
    let mut mistyped = false;
    let specs = PerMeasurand::from_fn(|m| {
        let at = 2 + 2 * m as usize;
        match (&args[at], &args[at + 1]) {
            (Variant::Double(nominal_mm), Variant::Byte(grade)) => MeasurandSpec {
                nominal_mm: *nominal_mm,
                grade: *grade,
                lower_mm: None,
                upper_mm: None,
            },
            _ => {
                mistyped = true;
                MeasurandSpec {
                    nominal_mm: f64::NAN,
                    grade: 0,
                    lower_mm: None,
                    upper_mm: None,
                }
            }
        }
    });
    if mistyped {
        return Err(StatusCode::BadTypeMismatch);
    }
    Ok(Recipe {
        id,
        name,
        specs,
        profile: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calls_decode_to_what_the_modbus_registers_ask() {
        assert_eq!(
            decode("Results.Acknowledge", &[Variant::UInt16(12)]),
            Ok(MethodCall::Acknowledge(12))
        );
        assert_eq!(
            decode("Device.SetMeasuring", &[Variant::Boolean(false)]),
            Ok(MethodCall::SetMeasuring(false))
        );
        let args = [
            Variant::UInt16(9),
            Variant::from("aliquot"),
            Variant::Double(150.17),
            Variant::Byte(1),
            Variant::Double(37.0),
            Variant::Byte(2),
            Variant::Double(25.98),
            Variant::Byte(3),
        ];
        let Ok(MethodCall::SelectRecipe(recipe)) = decode("Recipe.Select", &args) else {
            panic!("not a recipe")
        };
        assert_eq!((recipe.id, recipe.name.as_str()), (9, "aliquot"));
        assert_eq!(recipe.specs[Measurand::Width].nominal_mm, 37.0);
        assert_eq!(recipe.specs[Measurand::Thickness].grade, 3);
        let declared = methods();
        let select = declared
            .iter()
            .find(|m| m.name == "Select")
            .expect("Select");
        assert_eq!(select.inputs.len(), args.len(), "declared as decoded");
    }

    #[test]
    fn a_wrong_argument_is_refused_with_its_status() {
        assert_eq!(
            decode("Results.Acknowledge", &[Variant::UInt32(12)]),
            Err(StatusCode::BadTypeMismatch)
        );
        assert_eq!(
            decode("Results.Acknowledge", &[]),
            Err(StatusCode::BadArgumentsMissing)
        );
        assert_eq!(
            decode(
                "Device.SetMeasuring",
                &[Variant::Boolean(true), Variant::Boolean(true)]
            ),
            Err(StatusCode::BadTooManyArguments)
        );
        assert_eq!(
            decode("Recipe.Select", &[Variant::UInt16(1)]),
            Err(StatusCode::BadArgumentsMissing)
        );
        assert_eq!(
            decode("Device.Reboot", &[]),
            Err(StatusCode::BadMethodInvalid)
        );
    }
}
