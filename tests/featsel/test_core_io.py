"""featsel.io directly: ARFF quoting, header detection, target rules, shared data sets."""

from __future__ import annotations

import numpy as np
import pytest

from featsel.errors import FeatselInputError
from featsel.io import load_dataset, read_table, write_table


def test_arff_quoted_names_values_comments_and_case(tmp_path):
    p = tmp_path / "q.arff"
    p.write_text(
        "% a comment\n@RELATION 'my data'\n\n"
        "@attribute 'width (cm)' NUMERIC\n@Attribute \"h\" integer\n@attribute x real\n"
        "@attribute label {'a,b', c}\n"
        "@DATA\n% rows\n1.5, 2, 3e-1, 'a,b'\n2.5,3,4,c\n"
    )
    t = read_table(p)
    assert t.feature_names == ["width (cm)", "h", "x"]
    assert t.target_name == "label"  # nominal last attribute (no 'class' column)
    np.testing.assert_array_equal(t.X, [[1.5, 2, 0.3], [2.5, 3, 4]])
    assert t.y.tolist() == ["a,b", "c"]
    out = write_table(t, [2, 0])
    assert out.splitlines() == ["x,width (cm),label", '3e-1,1.5,"a,b"', "4,2.5,c"]


def test_arff_numeric_last_attribute_means_no_target(tmp_path):
    p = tmp_path / "n.arff"
    p.write_text("@relation r\n@attribute a numeric\n@attribute b numeric\n@data\n1,2\n3,5\n")
    t = read_table(p)
    assert t.target_name is None and t.y is None and t.X.shape == (2, 2)


def test_csv_without_header_and_class_column_any_case(tmp_path):
    p = tmp_path / "nohead.csv"
    p.write_text("1,2,3\n4,5,6\n")
    t = read_table(p)
    assert t.feature_names == ["f1", "f2", "f3"] and t.X.shape == (2, 3) and t.y is None
    p = tmp_path / "Class.csv"
    p.write_text("u,v,CLASS\n1,2,x\n3,4,y\n")
    t = read_table(p)
    assert t.target_name == "CLASS" and t.feature_names == ["u", "v"]
    with pytest.raises(FeatselInputError, match="column 'CLASS' is not numeric"):
        read_table(p, target="v")  # another target: CLASS becomes a feature, and it is not numeric


def test_duplicate_columns_rejected(tmp_path):
    p = tmp_path / "dup.csv"
    p.write_text("a,a,class\n1,2,x\n3,4,y\n")
    with pytest.raises(FeatselInputError, match="duplicate column name 'a'"):
        read_table(p)


@pytest.mark.parametrize("name, shape, n_classes", [("sonar", (208, 60), 2), ("ionosphere", (351, 34), 2),
                                                     ("ecoli", (336, 7), 8)])
def test_load_dataset(name, shape, n_classes):
    X, y, names = load_dataset(name)
    assert X.shape == shape and X.dtype == np.float64 and len(names) == shape[1]
    assert len(set(y.tolist())) == n_classes and y.dtype.kind == "U"


def test_load_dataset_unknown_name_and_dir(tmp_path):
    with pytest.raises(FeatselInputError, match="unknown data set 'iris'"):
        load_dataset("iris")
    with pytest.raises(FeatselInputError, match="does not exist"):
        load_dataset("sonar", tmp_path / "nope")
